"""The default variant is ``extended`` everywhere; ``paper`` reproduces the paper when asked for."""

import inspect

import numpy as np

import coahrs
from coahrs import cli, tuning
from coahrs.io import example_recording, read_orientation, write_recording
from coahrs.pipeline import EstimationOptions


def test_the_library_defaults_to_extended():
    rec = example_recording().slice(0, 3000)
    args = (rec.gyr, rec.acc, rec.mag)
    default = coahrs.estimate(*args, rate_hz=rec.rate_hz, frame="ENU")
    np.testing.assert_array_equal(default, coahrs.estimate(*args, rate_hz=rec.rate_hz, frame="ENU", variant="extended"))
    paper = coahrs.estimate(*args, rate_hz=rec.rate_hz, frame="ENU", variant="paper")
    assert not np.array_equal(default, paper)
    assert coahrs.Observer(rec.rate_hz).variant == "extended"
    np.testing.assert_array_equal(coahrs.estimate_many([rec], rate_hz=rec.rate_hz, frame="ENU")[0], default)
    assert coahrs.default_params() == coahrs.default_params("extended")
    assert EstimationOptions().variant == "extended"
    for fn in (tuning.tune, tuning.search_space, tuning.validate):
        assert inspect.signature(fn).parameters["variant"].default == "extended", fn


def test_the_commands_default_to_extended_and_run_paper_when_asked(tmp_path, capsys):
    rec = example_recording().slice(0, 3000)
    path = tmp_path / "in.npz"
    write_recording(path, rec)
    for variant, extra in (("extended", []), ("paper", ["--variant", "paper"])):
        out = tmp_path / f"{variant}.parquet"
        assert cli.main(["run", str(path), "-o", str(out), *extra]) == 0
        want = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant=variant)
        np.testing.assert_array_equal(read_orientation(out)["quat"], want)
    capsys.readouterr()
    parser = cli.build_parser()
    for command in (["run", "x", "-o", "y.csv"], ["eval", "x"], ["plot", "x"], ["report", "x", "-o", "r.html"],
                    ["batch", "x", "-o", "d"], ["tune", "x", "-o", "p.json"]):
        args = parser.parse_args(command)
        assert cli._resolve_variant(args, None) == "extended", command
