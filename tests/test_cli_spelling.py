"""The command line names its own options in messages (``--rate HZ``), never Python keywords."""

import warnings

import numpy as np
import pytest

from coahrs import cli, errors
from coahrs.io import RecordingError, example_recording, write_recording


class HintedError(ValueError):
    """An error as coahrs.io's RecordingError carries its fix: ``option`` and ``message(spell)``."""

    def __init__(self, problem, option):
        self.problem, self.option = problem, option
        super().__init__(self.message(lambda k, v: f"{k}={v!r}"))

    def message(self, spell):
        return f"a.csv: {self.problem}; pass {spell(*self.option)}"


class HintedWarning(UserWarning):
    def __init__(self, problem, option):
        self.problem, self.option = problem, option
        super().__init__(self.message(lambda k, v: f"{k}={v!r}"))

    def message(self, spell):
        return f"a.csv: {self.problem}; pass {spell(*self.option)}"


@pytest.mark.parametrize("option, spelled", [
    (("columns", "gyr_x=NAME"), "--column gyr_x=NAME"),
    (("rate_hz", None), "--rate HZ"),
    (("rate_hz", "100"), "--rate 100"),
    (("format", "csv"), "--format csv"),
    (("time_unit", "ms"), "--time-unit ms"),
    (("gyr_unit", "deg/s"), "--gyr-unit deg/s"),
    (("acc_unit", "g"), "--acc-unit g"),
    (("chunk_samples", 0), "--chunk-samples 0"),
    (("extra", "speed"), "--outputs speed"),
    (("reference", None), "--reference REF"),
])
def test_each_keyword_has_its_command_line_spelling(option, spelled):
    assert cli.spell_option(*option) == spelled


def test_an_error_carrying_its_option_is_spelled_for_the_command_line():
    err = HintedError("no gyroscope columns", ("columns", "gyr_x=NAME"))
    assert "columns='gyr_x=NAME'" in str(err)
    assert errors.classify(err, cli.spell_option) == (errors.EXIT_INPUT,
                                                      "a.csv: no gyroscope columns; pass --column gyr_x=NAME")
    plain = ValueError("a.csv: no gyroscope columns")             # no option attribute: the message as it is
    assert errors.classify(plain, cli.spell_option) == (errors.EXIT_INPUT, "a.csv: no gyroscope columns")


def test_main_spells_the_options_of_errors_and_warnings(monkeypatch, capsys, tmp_path):
    def fail(*args, **kwargs):
        warnings.warn(HintedWarning("the accelerometer looks like g", ("acc_unit", "g")))
        raise HintedError("no sampling rate", ("rate_hz", "100"))

    monkeypatch.setattr(cli, "run_file", fail)
    assert cli.main(["run", str(tmp_path / "a.csv"), "-o", str(tmp_path / "o.csv")]) == errors.EXIT_INPUT
    err = capsys.readouterr().err.splitlines()
    assert err == ["coahrs: warning: a.csv: the accelerometer looks like g; pass --acc-unit g",
                   "coahrs: error: a.csv: no sampling rate; pass --rate 100"]


@pytest.mark.parametrize("args, expect, message", [
    (["--initial-quat", "0,0,0,0"], 2, "--initial-quat 0.0,0.0,0.0,0.0: expected four finite numbers"),
    (["--initial-gyr-bias", "0.1,0.2"], 2, "--initial-gyr-bias '0.1,0.2': expected three numbers X,Y,Z"),
    (["--initial-gyr-bias", "nan,0,0"], 2, "--initial-gyr-bias nan,0.0,0.0: expected three finite numbers"),
    (["--variant", "paper", "--initial-gyr-bias", "0.1,0,0"], 2, "belongs to the extended and offline variants"),
    (["--variant", "paper", "--set", "init_time_s=-1"], 2, "init_time_s"),
    (["--set", "init_time_s=3"], 2, "'init_time_s' belongs to --variant paper"),
    (["--outputs", "bias,speed"], 2, "--outputs speed: choose from bias, flags"),
    (["--variant", "paper", "--set", "k_lin_incl=0.5"], 2,
     "parameter 'k_lin_incl' belongs to the extended and offline variants, not to --variant paper"),
    (["--set", "k_lin=0.5"], 2, "parameter 'k_lin' belongs to --variant paper; the extended variant takes"),
    (["--column", "gyro=GX"], 2, "--column gyro=GX: unknown role; the roles are time, gyr_x"),
])
def test_errors_of_the_command_line_name_its_options(capsys, tmp_path, args, expect, message):
    path = tmp_path / "in.npz"
    write_recording(path, example_recording().slice(0, 100))
    assert cli.main(["run", str(path), "-o", str(tmp_path / "o.csv"), *args]) == expect
    err = capsys.readouterr().err
    assert err.startswith("coahrs: error: ") and message in err, err
    for keyword in ("initial_quat=", "extra=", "chunk_samples=", "columns=", "rate_hz", "variant="):
        assert keyword not in err


def test_suffix_and_reference_errors_name_the_options(capsys, tmp_path):
    path = tmp_path / "in.npz"
    write_recording(path, example_recording().slice(0, 100))
    assert cli.main(["run", str(path), "-o", str(tmp_path / "o.txt")]) == errors.EXIT_USAGE
    assert capsys.readouterr().err.startswith(f"coahrs: error: -o {tmp_path / 'o.txt'}: an orientation file")
    assert cli.main(["run", str(path), "-o", str(tmp_path / "o.csv")]) == errors.EXIT_OK
    capsys.readouterr()
    assert cli.main(["eval", str(tmp_path / "o.csv")]) == errors.EXIT_USAGE
    assert "give the recording that holds the reference with --reference REF" in capsys.readouterr().err


def test_reader_errors_name_command_line_options(capsys, tmp_path):
    """With the io package's RecordingError(option=...): the fix as an option of the command line."""
    path = tmp_path / "no_rate.csv"
    rec = example_recording()
    np.savetxt(path, np.column_stack([rec.gyr[:50], rec.acc[:50]]), delimiter=",",
               header="gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z", comments="")
    assert cli.main(["run", str(path), "-o", str(tmp_path / "o.csv")]) == errors.EXIT_INPUT
    err = capsys.readouterr().err
    assert "--rate" in err and "rate_hz" not in err, err


@pytest.mark.parametrize("suffix", [".npz", ".hdf5"])
def test_columns_for_a_format_that_names_its_own_datasets(capsys, tmp_path, suffix):
    """--column on a BROAD or .npz file: a usage error that says which formats take it, in words
    that fit the command line and Python alike (it said "columns= applies to ...")."""
    path = tmp_path / f"in{suffix}"
    if suffix == ".npz":
        write_recording(path, example_recording().slice(0, 100))
    else:
        import h5py

        rec = example_recording().slice(0, 100)
        with h5py.File(path, "w") as f:
            f.attrs["sampling_rate"] = rec.rate_hz
            f["imu_gyr"], f["imu_acc"], f["imu_mag"] = rec.gyr, rec.acc, rec.mag
    assert cli.main(["run", str(path), "--column", "gyr_x=a", "-o", str(tmp_path / "o.csv")]) == errors.EXIT_USAGE
    err = capsys.readouterr().err
    assert "columns can be chosen in csv, xsens, xsens_dot, parquet, mind_monitor files only" in err and "columns=" not in err, err
    assert not (tmp_path / "o.csv").exists()
