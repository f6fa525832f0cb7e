"""Units told by physics (coahrs.io.units) and their use by the readers and `coahrs inspect`."""

import glob
import json
import math
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from profiles import examples

from coahrs import sim
from coahrs.frames import STANDARD_GRAVITY
from coahrs.io import (RecordingError, UnitWarning, example_recording, inspect_recording, iter_recording,
                       read_recording)
from coahrs.io.units import assess

GYR = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
ACC = {"m/s2": 1.0, "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY * 1e-3}


def marg(max_rate_dps=5.0, duration_s=20.0, rate_hz=100.0, seed=1):
    return sim.make_recording("random", duration_s=duration_s, rate_hz=rate_hz, seed=seed,
                              max_rate_dps=max_rate_dps)


def write_csv(path, m, gyr_unit="rad/s", acc_unit="m/s2", names=None, n=None, mag=False):
    """A CSV of the simulated recording ``m`` with the sensors in the given units (and the field,
    0.5 gauss in the simulation, as µT)."""
    n = n or len(m)
    names = names or ["time", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]
    columns = [m.t_s[:n], m.gyr[:n] / GYR[gyr_unit], m.acc[:n] / ACC[acc_unit]]
    if mag:
        names, columns = names + ["mag_x", "mag_y", "mag_z"], columns + [m.mag[:n] * 100.0]
    data = np.column_stack(columns)
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    return path


@pytest.mark.parametrize("max_rate_dps", [5.0, 200.0])
@pytest.mark.parametrize("unit", list(GYR))
def test_gyroscope_unit_from_gravity_turning_slow_and_fast(unit, max_rate_dps):
    m = marg(max_rate_dps)
    assert np.degrees(np.linalg.norm(m.gyr, axis=1)).max() <= max_rate_dps + 5.0   # bias and noise
    f = assess(m.gyr / GYR[unit], m.acc, m.rate_hz, m.t_s)
    assert f["gyr"].unit == unit, f["gyr"].evidence
    assert f["acc"].unit == "m/s2"
    assert "gravity turned" in f["gyr"].evidence and f"° as {unit}" in f["gyr"].evidence


@pytest.mark.parametrize("unit", list(ACC))
def test_accelerometer_unit_from_the_norm_at_rest(unit):
    m = sim.make_recording("static", duration_s=5.0, rate_hz=100.0, seed=3)
    f = assess(m.gyr, m.acc / ACC[unit], m.rate_hz, m.t_s)
    assert f["acc"].unit == unit and "at rest" in f["acc"].evidence
    assert f["gyr"].unit is None                                                   # no turning: undecided


def test_rotation_about_gravity_alone_is_told_by_the_magnetic_field():
    t = np.arange(0, 20, 0.01)
    yaw_rate = np.radians(4.0) * np.sin(2 * np.pi * 0.1 * t)               # ≤ 4 °/s about the vertical
    yaw = np.cumsum(yaw_rate) * 0.01
    gyr = np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw_rate])
    acc = np.tile([0.0, 0.0, STANDARD_GRAVITY], (len(t), 1))
    field = np.array([20.0, 0.0, -40.0])
    mag = np.column_stack([field[0] * np.cos(yaw), -field[0] * np.sin(yaw), np.full_like(t, field[2])])
    f = assess(np.degrees(gyr), acc, 100.0, t, mag)
    assert f["gyr"].unit == "deg/s", f["gyr"].evidence
    assert "the magnetic field turned" in f["gyr"].evidence
    assert f["mag"].unit == "uT"
    assert assess(np.degrees(gyr), acc, 100.0, t)["gyr"].unit is None              # without it: undecided


def test_too_short_is_undecided():
    m = marg(200.0, duration_s=0.15)
    f = assess(m.gyr, m.acc, m.rate_hz, m.t_s)
    assert f["gyr"].unit is None and "too short" in f["gyr"].evidence


def test_example_recording_is_rad_s_and_m_s2():
    rec = example_recording()
    f = assess(rec.gyr, rec.acc, rec.rate_hz, rec.t_s, rec.mag)
    assert f["gyr"].unit == "rad/s" and f["acc"].unit == "m/s2" and f["mag"].unit == "uT"
    # Fast rotation (up to 1400 °/s): linear acceleration hides gravity, the field's turning tells.
    assert "the magnetic field turned" in f["gyr"].evidence
    wrong = assess(np.degrees(rec.gyr), rec.acc / STANDARD_GRAVITY, rec.rate_hz, rec.t_s, rec.mag)
    assert wrong["gyr"].unit == "deg/s" and wrong["acc"].unit == "g"
    assert assess(rec.gyr * 1e3, rec.acc, rec.rate_hz, rec.t_s, rec.mag)["gyr"].unit == "mrad/s"


@pytest.mark.parametrize("unit", ["deg/s", "mrad/s"])
def test_undeclared_units_are_inferred_and_stated(tmp_path, unit):
    m = marg(5.0)
    p = write_csv(tmp_path / "slow.csv", m, gyr_unit=unit, acc_unit="g")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitWarning)
        rec = read_recording(p)
    np.testing.assert_allclose(rec.gyr, m.gyr, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rec.acc, m.acc, rtol=1e-6, atol=1e-6)
    assert rec.unit_evidence["gyr"]["file_unit"] == unit and rec.unit_evidence["gyr"]["source"] == "inferred"
    assert rec.unit_evidence["acc"]["file_unit"] == "g" and rec.unit_evidence["acc"]["source"] == "inferred"
    chunks = list(iter_recording(p, chunk_samples=300))
    np.testing.assert_array_equal(np.concatenate([c.gyr for c in chunks]), rec.gyr)
    assert all(c.unit_evidence == rec.unit_evidence for c in chunks)


def test_a_declared_unit_the_data_contradict_is_refused_with_the_evidence(tmp_path):
    m = marg(5.0)
    names = ["time", "gyr_x_deg_s", "gyr_y_deg_s", "gyr_z_deg_s", "acc_x", "acc_y", "acc_z"]
    p = write_csv(tmp_path / "wrong.csv", m, gyr_unit="rad/s", names=names)        # says deg/s, is rad/s
    with pytest.raises(RecordingError, match=r"the gyroscope is in deg/s \(column name\), but the data say rad/s: "
                                             r"gravity turned .*° in total between t=.*; pass gyr_unit='rad/s'$") as e:
        read_recording(p)
    assert e.value.option == ("gyr_unit", "rad/s")
    names = ["time", "gyr_x", "gyr_y", "gyr_z", "acc_x_g", "acc_y_g", "acc_z_g"]
    p = write_csv(tmp_path / "wrong_g.csv", m, names=names)                      # says g, is m/s²
    with pytest.raises(RecordingError, match=r"accelerometer is in g \(column name\), but the data say m/s2: .*"
                                             r"norm .* is 9\.8.*; pass acc_unit='m/s2'$"):
        read_recording(p)


def test_an_explicit_option_is_trusted_but_a_contradiction_warns(tmp_path):
    m = marg(5.0)
    p = write_csv(tmp_path / "rad.csv", m)
    with pytest.warns(UnitWarning, match=r"gyroscope is in deg/s \(option\), but the data say rad/s.*"
                                         r"pass gyr_unit='rad/s'$"):
        rec = read_recording(p, gyr_unit="deg/s")
    np.testing.assert_allclose(rec.gyr, m.gyr * math.pi / 180.0, rtol=1e-6, atol=1e-12)
    assert rec.unit_evidence["gyr"]["source"] == "option"


def test_an_undecided_gyroscope_over_50_rad_s_is_refused_saying_what_to_pass(tmp_path):
    m = sim.make_recording("static", duration_s=3.0, rate_hz=100.0, seed=3)
    m.gyr[:] = np.array([80.0, 0.0, 0.0])                     # no turning of gravity to go by
    p = write_csv(tmp_path / "fast.csv", m)
    with pytest.raises(RecordingError, match=r"cannot tell the gyroscope's unit \(deg/s or mrad/s; not rad/s\).*"
                                             r"over 50 rad/s as rad/s; give the unit the sensor's documentation states; "
                                             r"pass gyr_unit='deg/s'$"):
        read_recording(p)
    assert read_recording(p, gyr_unit="deg/s").unit_evidence["gyr"]["source"] == "option"


def test_an_undeclared_unit_the_data_do_not_tell_is_refused_with_the_evidence_and_the_option(tmp_path):
    # made-up numbers: gravity does not turn as the gyroscope says, in any unit
    rng = np.random.default_rng(0)
    n = 1000
    made_up = np.column_stack([np.arange(n) / 100.0, rng.normal(0.0, 0.5, (n, 3)),
                               rng.normal(0.0, 0.2, (n, 3)) + [0.0, 0.0, 9.81]])
    p = tmp_path / "made_up.csv"
    np.savetxt(p, made_up, delimiter=",", header="time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z", comments="")
    refusal = (re.escape(f"{p}: cannot tell the gyroscope's unit (rad/s, deg/s or mrad/s), which neither the file "
                         "nor an option declares: gravity turned ") + r".*no unit fits clearly"
               + re.escape("; give the unit the sensor's documentation states; pass gyr_unit='deg/s'") + "$")
    with pytest.raises(RecordingError, match=refusal) as info:
        read_recording(p)
    assert info.value.option == ("gyr_unit", "deg/s")
    with pytest.raises(RecordingError, match=refusal):
        list(iter_recording(p, chunk_samples=7))
    rec = read_recording(p, gyr_unit="rad/s")                          # the option it names reads it
    assert rec.unit_evidence["gyr"]["source"] == "option" and rec.unit_evidence["acc"]["source"] == "inferred"
    ins = inspect_recording(p)                                         # shown before anything runs
    assert [e.option for e in ins.problems] == [("gyr_unit", "deg/s")]
    assert ins.units["gyr"]["source"] == "assumed"
    # a sensor lying still: no turning to go by
    still = write_csv(tmp_path / "still.csv", sim.make_recording("static", duration_s=5.0, rate_hz=100.0, seed=3))
    with pytest.raises(RecordingError, match=r"cannot tell the gyroscope's unit \(rad/s, deg/s or mrad/s\).*: "
                                             r"gravity turned .*; pass gyr_unit='deg/s'$"):
        read_recording(still)
    assert read_recording(still, gyr_unit="rad/s").unit_evidence["acc"]["file_unit"] == "m/s2"
    # too short for any evidence: 0.1 s, the gyroscope's unit in the names, the accelerometer's nowhere
    m = marg(50.0)
    names = ["time", "gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s", "acc_x", "acc_y", "acc_z"]
    short = write_csv(tmp_path / "short.csv", m, names=names, n=10)
    with pytest.raises(RecordingError, match=re.escape(f"{short}: cannot tell the accelerometer's unit (m/s2, g or mg)")
                       + r".*samples are too few to tell; give the unit the sensor's documentation states; "
                       r"pass acc_unit='g'$"):
        read_recording(short)
    np.testing.assert_allclose(read_recording(short, acc_unit="m/s2").acc, m.acc[:10], rtol=1e-8)


def test_raw_counts_too_fast_in_every_unit_are_refused_saying_why(tmp_path):
    """Regression (explore run, issue 12): a gyroscope over 50 rad/s in every unit coahrs reads
    (raw counts of a 16-bit ADC) raised IndexError looking for a unit to suggest; it is a
    RecordingError saying the data are too fast in every unit, and to convert them."""
    m = marg(200.0, duration_s=5.0)
    counts = m.gyr * (180.0 / math.pi) * 16.4 * 1000.0      # far past 50 rad/s even read as mrad/s
    p = tmp_path / "counts.csv"
    np.savetxt(p, np.column_stack([m.t_s, counts, m.acc]), delimiter=",", comments="", fmt="%.9g",
               header="time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z")
    with pytest.raises(RecordingError, match=r"too fast for an IMU in any unit coahrs reads \(rad/s, deg/s, "
                                             r"mrad/s\).*raw counts\? convert them"):
        read_recording(p)


def test_one_spike_does_not_rule_a_unit_out(tmp_path):
    """Regression (explore run, issue 12): one junk cell of 1e5 in a 12-row file ruled out every
    unit (the peak alone decided) and refused a file whose other rows fit rad/s. A unit is ruled
    out by at least 3 samples, and 1 %, over 50 rad/s."""
    m = marg(5.0, duration_s=0.12)
    gyr = m.gyr.copy()
    gyr[0, 0] = 1e5
    f = assess(gyr, m.acc, m.rate_hz, m.t_s)
    assert f["gyr"].ruled_out == ()
    gyr[:3, 0] = 1e5
    assert set(assess(gyr, m.acc, m.rate_hz, m.t_s)["gyr"].ruled_out) == set(GYR)


@given(seed=st.integers(0, 10_000), true=st.sampled_from(list(GYR)), said=st.sampled_from(list(GYR)),
       max_rate=st.sampled_from([3.0, 5.0, 30.0, 300.0]), rate=st.sampled_from([50.0, 100.0, 285.7]),
       acc_true=st.sampled_from(["m/s2", "g"]), kind=st.sampled_from(["random", "human", "robot"]))
@examples(12)
@example(seed=2002, true="rad/s", said="rad/s", max_rate=3.0, rate=50.0, acc_true="m/s2", kind="human")
def test_no_wrong_unit_runs_silently(tmp_path_factory, seed, true, said, max_rate, rate, acc_true, kind):
    if kind == "random":
        m = marg(max_rate, duration_s=8.0, rate_hz=rate, seed=seed)
    else:
        m = sim.make_recording(kind, duration_s=8.0, rate_hz=rate, seed=seed)
    suffix = {"rad/s": "rad_s", "deg/s": "deg_s", "mrad/s": "mrad_s"}[said]
    # the accelerometer declared too: this file is about the gyroscope's declaration (explore run,
    # issue 12: human-like motion, seed 2002, left an undeclared accelerometer undecided: refused)
    acc_suffix = {"m/s2": "m_s2", "g": "g"}[acc_true]
    names = ["time"] + [f"gyr_{a}_{suffix}" for a in "xyz"] + [f"acc_{a}_{acc_suffix}" for a in "xyz"]
    d = tmp_path_factory.mktemp("prop")
    # Human and robot motion: linear acceleration hides gravity's turning, the field tells.
    declared = write_csv(d / "declared.csv", m, gyr_unit=true, acc_unit=acc_true, names=names, mag=True)
    if said != true:
        with pytest.raises(RecordingError, match="but the data say"):
            read_recording(declared)
    else:
        rec = read_recording(declared)
        np.testing.assert_allclose(rec.gyr, m.gyr, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(rec.acc, m.acc, rtol=1e-6, atol=1e-6)
    plain = write_csv(d / "plain.csv", m, gyr_unit=true, acc_unit=acc_true, mag=True)
    try:
        rec = read_recording(plain)
    except RecordingError as exc:
        assert "cannot tell" in str(exc)
    else:
        assert rec.unit_evidence["gyr"]["file_unit"] == true and rec.unit_evidence["acc"]["file_unit"] == acc_true


def test_inspect_recording_says_what_would_be_read(tmp_path):
    m = marg(5.0)
    p = write_csv(tmp_path / "slow.csv", m, gyr_unit="deg/s", acc_unit="g")
    ins = inspect_recording(p)
    assert ins.format == "csv" and ins.samples == len(m) and ins.rate_hz == pytest.approx(100.0)
    assert ins.columns["gyr_x"] == "gyr_x" and ins.time["column"] == "time" and ins.rate_from == "time stamps"
    assert ins.units["gyr"]["file_unit"] == "deg/s" and ins.units["gyr"]["source"] == "inferred"
    assert not ins.problems and ins.gaps == 0
    text = ins.text()
    assert "gyroscope: deg/s (inferred); gravity turned" in text and "accelerometer: g (inferred)" in text
    d = json.loads(json.dumps(ins.to_dict()))
    assert d["units"]["acc"]["file_unit"] == "g" and d["problems"] == []
    names = ["time", "gyr_x_deg_s", "gyr_y_deg_s", "gyr_z_deg_s", "acc_x", "acc_y", "acc_z"]
    wrong = inspect_recording(write_csv(tmp_path / "w.csv", m, names=names, acc_unit="m/s2"))
    assert [p.option for p in wrong.problems] == [("gyr_unit", "rad/s")]


def cli(*args):
    return subprocess.run([sys.executable, "-m", "coahrs", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_cli_inspect_text_and_json(tmp_path):
    m = marg(5.0, duration_s=10.0)
    p = write_csv(tmp_path / "slow.csv", m, gyr_unit="deg/s")
    names = ["time", "gyr_x_deg_s", "gyr_y_deg_s", "gyr_z_deg_s", "acc_x", "acc_y", "acc_z"]
    w = write_csv(tmp_path / "w.csv", m, names=names)
    r = cli("inspect", p, w)
    assert r.returncode == 1, r.stderr
    assert f"slow.csv: format csv, {len(m)} samples" in r.stdout and "gyroscope: deg/s (inferred)" in r.stdout
    assert "problem:" in r.stdout and "pass --gyr-unit rad/s" in r.stdout and "gyr_unit=" not in r.stdout
    r = cli("inspect", tmp_path / "missing.csv")
    assert r.returncode == 1 and r.stdout.splitlines()[1:] == [f"  problem: {tmp_path / 'missing.csv'}: no such file"]
    r = cli("inspect", p, "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d[0]["units"]["gyr"]["file_unit"] == "deg/s" and d[0]["format"] == "csv"


def test_cli_run_prints_the_units_line(tmp_path):
    m = marg(5.0, duration_s=10.0)
    p = write_csv(tmp_path / "slow.csv", m, gyr_unit="deg/s", acc_unit="g")
    r = cli("run", p, "-o", tmp_path / "o.csv", "--no-mag")
    assert r.returncode == 0, r.stderr
    assert "csv, 100 Hz (time stamps), gyr deg/s (inferred), acc g (inferred)" in r.stdout


def test_new_user_path_no_options_on_the_example_and_a_refusal_naming_the_option(tmp_path):
    # the shipped example as a plain CSV in deg/s and g without units in the names: the data tell
    ex = example_recording()
    data = np.column_stack([np.arange(len(ex)) / ex.rate_hz, np.degrees(ex.gyr), ex.acc / STANDARD_GRAVITY, ex.mag])
    p = tmp_path / "example.csv"
    np.savetxt(p, data, delimiter=",", header="time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z",
               comments="", fmt="%.9g")
    r = cli("run", p, "-o", tmp_path / "plain.csv")
    assert r.returncode == 0, r.stderr
    assert "gyr deg/s (inferred), acc g (inferred)" in r.stdout
    r = cli("run", p, "-o", tmp_path / "told.csv", "--gyr-unit", "deg/s", "--acc-unit", "g")
    assert r.returncode == 0, r.stderr
    plain, told = (np.loadtxt(tmp_path / f, delimiter=",", skiprows=1) for f in ("plain.csv", "told.csv"))
    np.testing.assert_array_equal(plain, told)
    # made-up numbers without units: refused in one line that names the option, nothing written
    rng = np.random.default_rng(1)
    made_up = np.column_stack([np.arange(2000) / 100.0, rng.normal(0.0, 0.5, (2000, 3)),
                               rng.normal(0.0, 0.2, (2000, 3)) + [0.0, 0.0, 9.81]])
    q = tmp_path / "made_up.csv"
    np.savetxt(q, made_up, delimiter=",", header="time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z", comments="")
    r = cli("run", q, "-o", tmp_path / "out.csv")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0].startswith(f"coahrs: error: {q}: cannot tell the gyroscope's unit")
    assert lines[0].endswith("; pass --gyr-unit deg/s")
    assert not (tmp_path / "out.csv").exists()


BROAD = sorted(glob.glob("/work/shared/data/broad/*.hdf5"))
OPENAXES = "/work/shared/data/openaxes/synced_imu/circle-100"


@pytest.mark.skipif(not glob.glob(OPENAXES + "/*.csv"), reason="no OpenAXES recordings under /work/shared/data "
                                                               "(real data, not shipped with a clone)")
def test_real_robot_imus_forearm_inferred_wrist_refused_with_the_nearest_unit_as_hint():
    # OpenAXES (README: rad/s, m/s², no unit in the names). The forearm IMU turns gravity clearly;
    # on the wrist IMU the robot's vibration hides it: refused, the hint the unit the best fit is
    # nearest to (the true one), not a fixed example.
    forearm = read_recording(OPENAXES + "/radius_adx.csv", rate_hz=125.0)
    assert forearm.unit_evidence["gyr"]["source"] == "inferred" and forearm.unit_evidence["gyr"]["shown"] == "rad/s"
    with pytest.raises(RecordingError, match=r"no unit fits clearly; the best fit is nearest rad/s; .*"
                                             r"pass gyr_unit='rad/s'$") as info:
        read_recording(OPENAXES + "/carpus_adx.csv", rate_hz=125.0)
    assert info.value.option == ("gyr_unit", "rad/s")


@pytest.mark.skipif(not BROAD, reason="no BROAD trials under /work/shared/data/broad (real data)")
def test_real_broad_trials_are_rad_s_and_m_s2():
    for path in BROAD[:3]:
        rec = next(iter_recording(path, chunk_samples=20_000))
        assert rec.unit_evidence["gyr"]["shown"] == "rad/s" and rec.unit_evidence["acc"]["shown"] == "m/s2"
        for scale, unit in ((180.0 / math.pi, "deg/s"), (1e3, "mrad/s")):
            f = assess(rec.gyr * scale, rec.acc / STANDARD_GRAVITY, rec.rate_hz, rec.t_s, rec.mag)
            assert (f["gyr"].unit, f["acc"].unit) == (unit, "g"), (path, f["gyr"].evidence)


def test_time_steps_too_slow_for_an_imu_or_against_the_stated_rate_are_said(tmp_path):
    # 120 Hz written in ms into a column that declares no unit: read as s it is 0.12 Hz
    m = marg(30.0, duration_s=10.0, rate_hz=120.0)
    ms = write_csv(tmp_path / "ms.csv", m, names=["time", "gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s",
                                                 "acc_x", "acc_y", "acc_z"])
    data = np.loadtxt(ms, delimiter=",", skiprows=1)
    data[:, 0] *= 1e3
    np.savetxt(ms, data, delimiter=",", header="time,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x,acc_y,acc_z",
               comments="", fmt="%.9g")
    with pytest.warns(UnitWarning, match=r"the median time step is 8.33 s \(0.12 Hz\), too slow for an IMU "
                                         r"\(under 5 Hz\), if the time column 'time' is in seconds; "
                                         r"pass time_unit='ms'$"):
        read_recording(ms)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitWarning)
        assert read_recording(ms, time_unit="ms").rate_hz == pytest.approx(120.0)
    # 1.2 Hz is no IMU's rate either (the Xsens DOT stamps read as 100 µs ticks, issue 14)
    slow = write_csv(tmp_path / "slow.csv", sim.make_recording("random", duration_s=100.0, rate_hz=1.2, seed=2),
                     names=["time", "gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s", "acc_x", "acc_y", "acc_z"])
    with pytest.warns(UnitWarning, match=r"\(1.2 Hz\), too slow for an IMU"):
        read_recording(slow)
    # stamps at 120 Hz against a rate option of 100 Hz: said, with the rate of the stamps as the fix
    ok = write_csv(tmp_path / "ok.csv", m, names=["time", "gyr_x_rad_s", "gyr_y_rad_s", "gyr_z_rad_s",
                                                 "acc_x", "acc_y", "acc_z"])
    with pytest.warns(UnitWarning, match=r"the time stamps step 0.008333 s \(120 Hz\), but the rate_hz option gives "
                                         r"100 Hz; .*pass rate_hz=120$"):
        read_recording(ok, rate_hz=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitWarning)
        read_recording(ok, rate_hz=121.0)          # within the tolerance: clocks drift, a rate is rounded
