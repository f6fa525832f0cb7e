"""Recordings made of one file per sensor (coahrs.io.read_session, coahrs run FILE FILE / FOLDER).

The fixtures are a few rows written here in each vendor's layout (no vendor file is copied):

- phyphox CSV export: ``"Time (s)","Gyroscope x (rad/s)",...``, ``"Acceleration x (m/s^2)"``,
  ``"Magnetic Field x (µT)"`` plus an ``"Absolute ..."`` column (newer versions), ``"X (rad/s)"``
  (older ones); headers quoted, comma or semicolon with decimal comma (the export dialog's choices).
- Sensor Logger (awesome-sensor-logger README/UNITS.md): ``time,seconds_elapsed,z,y,x``, ``time``
  Unix ns; Gyroscope.csv rad/s, TotalAcceleration.csv m/s² with gravity, Accelerometer.csv
  without gravity, Gravity.csv, Magnetometer.csv µT, Metadata.csv.
- MbientLab MetaBase: ``epoch (ms),time (-13:00),elapsed (s),x-axis (g),...``, file names
  ``MetaWear_<date>_<MAC>_Accelerometer_100.000Hz_1.4.4.csv``.
- x-IMU3 GUI data logger: ``Inertial.csv`` ``Timestamp (us),Gyroscope X (deg/s),...,
  Accelerometer X (g),...`` and ``Magnetometer.csv`` ``Timestamp (us),X (a.u.),...``.
"""

import json
import math
import re
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from coahrs.io import (RecordingError, SpanWarning, UnitWarning, inspect_session, read_orientation, read_recording,
                       read_session)
from coahrs.io.inspection import line_of
from coahrs.io.timebase import align, interpolate
from profiles import examples

G = 9.80665
N = 60


def cli(*args):
    return subprocess.run([sys.executable, "-m", "coahrs", *map(str, args)], capture_output=True, text=True)


def write(path, lines, encoding="utf-8"):
    path.write_text("\n".join(lines) + "\n", encoding=encoding)
    return path


def ramp(t):
    """A known signal per axis, linear in time: linear interpolation gives it exactly."""
    t = np.asarray(t, dtype=np.float64)
    return np.column_stack([0.1 + 0.01 * t, -0.2 + 0.02 * t, 0.3 - 0.005 * t])


def phyphox_export(folder, sep=",", decimal="."):
    """A phyphox experiment with gyroscope 100 Hz, accelerometer 50 Hz (offset), magnetometer 20 Hz."""
    folder.mkdir(exist_ok=True)

    def num(v):
        text = f"{v:.9E}"
        return text.replace(".", ",") if decimal == "," else text

    def table(name, words, unit, t, v, absolute):
        q = '"'
        head = [q + "Time (s)" + q] + [q + f"{words} {a} ({unit})" + q for a in "xyz"] + [q + absolute + q]
        rows = [sep.join([num(ti)] + [num(x) for x in vi] + [num(float(np.linalg.norm(vi)))])
                for ti, vi in zip(t, v)]
        return write(folder / name, [sep.join(head)] + rows)

    tg = 0.01 * np.arange(N)
    ta = 0.003 + 0.02 * np.arange(N // 2 + 2)
    tm = 0.001 + 0.05 * np.arange(N // 5 + 2)
    table("Gyroscope.csv", "Gyroscope", "rad/s", tg, ramp(tg), "Absolute (rad/s)")
    table("Accelerometer.csv", "Acceleration", "m/s^2", ta, ramp(ta) + [0, 0, G], "Absolute acceleration (m/s^2)")
    table("Magnetometer.csv", "Magnetic Field", "µT", tm, 100 * ramp(tm), "Absolute field (µT)")
    return folder, tg


def test_phyphox_export_folder(tmp_path):
    folder, tg = phyphox_export(tmp_path / "phyphox")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = read_session(folder)
    # the accelerometer starts at 0.003 s: the gyroscope sample at 0 s is outside the common span
    assert [type(w.message) for w in caught] == [SpanWarning]
    assert "dropped 1 of 60 gyroscope samples" in str(caught[0].message) and "1 before" in str(caught[0].message)
    np.testing.assert_allclose(rec.t_s, tg[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec.gyr, ramp(tg[1:]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.acc, ramp(tg[1:]) + [0, 0, G], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.mag, 100 * ramp(tg[1:]), rtol=0, atol=1e-7)
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    assert rec.rate_hz == pytest.approx(100.0) and rec.name == "phyphox" and rec.source == str(folder)


def test_phyphox_semicolon_decimal_comma_and_zip(tmp_path):
    folder, tg = phyphox_export(tmp_path / "exp", sep=";", decimal=",")
    archive = tmp_path / "experiment.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for p in sorted(folder.iterdir()):
            zf.write(p, f"experiment/{p.name}")
        zf.writestr("meta/device.csv", '"property";"value"\n"deviceModel";"x"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpanWarning)
        a = read_session(folder)
        b = read_session(archive)
    np.testing.assert_allclose(a.acc, ramp(tg[1:]) + [0, 0, G], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.gyr, b.gyr)
    assert b.source == str(archive) and b.name == "experiment"


def test_phyphox_old_headers_as_a_list_of_files(tmp_path):
    t = 0.01 * np.arange(N)
    gyr = write(tmp_path / "Gyroscope.csv", ['"Time (s)","X (rad/s)","Y (rad/s)","Z (rad/s)"']
                + [f"{ti:.3f},{v[0]:.6f},{v[1]:.6f},{v[2]:.6f}" for ti, v in zip(t, ramp(t))])
    acc = write(tmp_path / "Accelerometer.csv", ['"Time (s)","X (m/s^2)","Y (m/s^2)","Z (m/s^2)"']
                + [f"{ti:.3f},0,0,9.81" for ti in t])
    rec = read_session([acc, gyr])            # any order: the units tell the sensors apart
    np.testing.assert_allclose(rec.gyr, ramp(t), atol=1e-6)
    assert rec.mag is None and rec.acc[0, 2] == pytest.approx(9.81) and len(rec) == N
    # a phyphox file alone: the message says to give the other sensors' files
    with pytest.raises(RecordingError, match="holds one sensor only .*together with the files of the other sensors"):
        read_recording(gyr)
    with pytest.raises(RecordingError, match="no accelerometer file among"):
        read_session([gyr])


def sensor_logger_export(folder, android=True):
    """Sensor Logger: time in Unix ns, z,y,x order; gyroscope 100 Hz, accelerometers 50 Hz."""
    folder.mkdir(exist_ok=True)
    t0 = 1_700_000_000_000_000_000

    def table(name, stamps, v):
        rows = [f"{s},{(s - t0) / 1e9:.9f},{float(x[2])!r},{float(x[1])!r},{float(x[0])!r}" for s, x in zip(stamps, v)]
        return write(folder / name, ["time,seconds_elapsed,z,y,x"] + rows)

    sg = t0 + 10_000_000 * np.arange(N, dtype=np.int64)
    sa = t0 + 5_000_000 + 20_000_000 * np.arange(N // 2, dtype=np.int64)
    sm = t0 + 1_000_000 + 50_000_000 * np.arange(N // 5 + 2, dtype=np.int64)
    sec = lambda s: (s - t0) / 1e9  # noqa: E731
    table("Gyroscope.csv", sg, ramp(sec(sg)))
    table("GyroscopeUncalibrated.csv", sg, ramp(sec(sg)) + 0.5)
    table("Accelerometer.csv", sa, 0 * ramp(sec(sa)))                        # user acceleration: gravity removed
    if android:
        table("TotalAcceleration.csv", sa, ramp(sec(sa)) + [0, 0, G])
    table("Gravity.csv", sa, 0 * ramp(sec(sa)) + [0, 0, G])
    table("Magnetometer.csv", sm, 10 * ramp(sec(sm)))
    table("MagnetometerUncalibrated.csv", sm, 10 * ramp(sec(sm)) + 3)
    write(folder / "Metadata.csv", ["version,device name,recording time,platform",
                                    "3,Pixel,2023-11-14_22-13-20,android"])
    write(folder / "Location.csv", ["time,seconds_elapsed,latitude,longitude", f"{t0},0,51.5,-0.1"])
    return folder, sg


def test_sensor_logger_folder_takes_total_acceleration(tmp_path):
    folder, sg = sensor_logger_export(tmp_path / "2023-11-14_22-13-20")
    # the accelerometer spans 5 ms to 585 ms: the gyroscope's samples at 0 and 590 ms are dropped
    with pytest.warns(SpanWarning, match=r"dropped 2 of 60 gyroscope samples .*\(1 before .*, 1 after"):
        rec = read_session(folder)
    t = sg[1:-1] / 1e9
    np.testing.assert_allclose(rec.t_s, t, rtol=0, atol=1e-6)
    sec = rec.t_s - 1_700_000_000
    np.testing.assert_allclose(rec.gyr, ramp(sec), atol=1e-9)                 # calibrated, not uncalibrated
    np.testing.assert_allclose(rec.acc, ramp(sec) + [0, 0, G], atol=1e-6)     # with gravity: TotalAcceleration
    np.testing.assert_allclose(rec.mag, 10 * ramp(sec), atol=1e-6)
    assert rec.units["mag"] == "uT" and rec.rate_hz == pytest.approx(100.0)
    # time steps keep their ns precision
    np.testing.assert_allclose(np.diff(rec.t_s), 0.01, rtol=0, atol=1e-6)
    # what inspect shows of the files not used, and why
    skipped = dict(inspect_session(folder).skipped)
    assert skipped[str(folder / "GyroscopeUncalibrated.csv")] == f"gives way to {folder / 'Gyroscope.csv'}"
    assert "acceleration without gravity" in skipped[str(folder / "Accelerometer.csv")]


def test_sensor_logger_without_gravity_is_never_the_accelerometer(tmp_path):
    folder, _ = sensor_logger_export(tmp_path / "ios", android=False)
    with pytest.raises(RecordingError, match=f"{folder}: no accelerometer file with gravity: .*Accelerometer.csv is "
                                             "acceleration without gravity.*TotalAcceleration.csv"):
        read_session(folder)
    with pytest.raises(RecordingError, match="Accelerometer.csv: Sensor Logger's Accelerometer.csv is acceleration "
                                             "without gravity"):
        read_session([folder / "Gyroscope.csv", folder / "Accelerometer.csv"])
    with pytest.raises(RecordingError, match="holds one sensor only .*Sensor Logger"):
        read_recording(folder / "Gyroscope.csv")


def metawear_files(folder, offset_ms=3):
    folder.mkdir(exist_ok=True)
    e0 = 1_547_473_786_995
    stem = "MetaWear_2019-01-14T14.22.49.165_C42732BE255C"

    def table(sensor, unit, epochs, v):
        rows = [f"{e},2019-01-14T14:49:{(e - e0) / 1000 + 46.995:06.3f},{(e - e0) / 1000:.3f},"
                f"{x[0]:.7g},{x[1]:.7g},{x[2]:.7g}" for e, x in zip(epochs, v)]
        return write(folder / f"{stem}_{sensor}_100.000Hz_1.4.4.csv",
                     [f"epoch (ms),time (-13:00),elapsed (s),x-axis ({unit}),y-axis ({unit}),z-axis ({unit})"] + rows)

    eg = e0 + 10 * np.arange(N)
    ea = e0 + offset_ms + 10 * np.arange(N)
    sec = lambda e: (e - e0) / 1000  # noqa: E731
    g = table("Gyroscope", "deg/s", eg, np.degrees(ramp(sec(eg))))
    a = table("Accelerometer", "g", ea, (ramp(sec(ea)) + [0, 0, G]) / G)
    m = table("Magnetometer", "T", ea, 1e-6 * 10 * ramp(sec(ea)))
    return g, a, m, eg


def test_metawear_files(tmp_path):
    g, a, m, eg = metawear_files(tmp_path / "mw")
    with pytest.warns(SpanWarning, match="1 before"):
        rec = read_session([g, a, m])
    sec = rec.t_s - 1_547_473_786.995
    np.testing.assert_allclose(rec.t_s, eg[1:] / 1000, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rec.gyr, ramp(sec), atol=1e-6)                   # deg/s -> rad/s
    np.testing.assert_allclose(rec.acc, ramp(sec) + [0, 0, G], atol=1e-4)        # g -> m/s2 (6 decimals in g)
    np.testing.assert_allclose(rec.mag, 10 * ramp(sec), atol=1e-5)               # T -> uT
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    with pytest.raises(RecordingError, match=r"holds one sensor only \(X, Y, Z in deg/s: gyroscope\); give it together"):
        read_recording(g)


def test_ximu3_inertial_and_magnetometer(tmp_path):
    t_us = 1_000_000 + 10_000 * np.arange(N)
    t = t_us / 1e6
    inertial = write(tmp_path / "Inertial.csv",
                     ["Timestamp (us),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
                      "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)"]
                     + [f"{s}," + ",".join(f"{x:.6f}" for x in np.degrees(ramp([ti])[0])) + ",0.000000,0.000000,1.000000"
                        for s, ti in zip(t_us, t)])
    tm = t_us[::4]
    mag = write(tmp_path / "Magnetometer.csv", ["Timestamp (us),X (a.u.),Y (a.u.),Z (a.u.)"]
                + [f"{s}," + ",".join(f"{x:.6f}" for x in ramp([s / 1e6])[0]) for s in tm])
    with pytest.warns(SpanWarning, match="3 after"):
        rec = read_session(tmp_path)
    np.testing.assert_allclose(rec.t_s, t[:-3], atol=1e-9)
    np.testing.assert_allclose(rec.gyr, ramp(t[:-3]), atol=1e-6)
    np.testing.assert_allclose(rec.acc[:, 2], G)
    np.testing.assert_allclose(rec.mag, ramp(t[:-3]), atol=1e-6)
    assert rec.units["mag"] == "a.u."
    with pytest.warns(SpanWarning):
        assert len(read_session([inertial, mag])) == len(rec)


def test_generic_per_sensor_files_with_different_clock_units(tmp_path):
    # the gyroscope in seconds, the accelerometer in ms: each converted to seconds first
    t = 5.0 + 0.01 * np.arange(N)
    g = write(tmp_path / "gyro.csv", ["time,gx,gy,gz"] + [f"{ti:.2f},{v[0]:.6f},{v[1]:.6f},{v[2]:.6f}"
                                                         for ti, v in zip(t, ramp(t))])
    a = write(tmp_path / "acc.csv", ["time_ms,acc_x,acc_y,acc_z"] + [f"{ti * 1000:.1f},0,0,9.8" for ti in t])
    # a ramp, no motion to tell the undeclared gyroscope's unit by: the option gives it
    rec = read_session([g, a], gyr_unit="rad/s")
    np.testing.assert_allclose(rec.t_s, t)
    np.testing.assert_allclose(rec.acc[:, 2], 9.8)


def test_files_that_do_not_overlap_are_refused(tmp_path):
    t = 0.01 * np.arange(N)
    g = write(tmp_path / "gyro.csv", ["time,gx,gy,gz"] + [f"{ti:.2f},0,0,0" for ti in t])
    a = write(tmp_path / "acc.csv", ["time,ax,ay,az"] + [f"{ti + 100:.2f},0,0,9.8" for ti in t])
    with pytest.raises(RecordingError) as info:
        read_session([g, a])
    msg = str(info.value)
    assert "do not overlap in time" in msg
    assert f"{g}: 0.000 s to 0.590 s" in msg and f"{a}: 100.000 s to 100.590 s" in msg


def test_a_folder_with_two_gyroscope_files_is_refused(tmp_path):
    folder, tg = phyphox_export(tmp_path / "two")
    (folder / "Gyroscope (2).csv").write_text((folder / "Gyroscope.csv").read_text(encoding="utf-8"), encoding="utf-8")
    with pytest.raises(RecordingError) as info:
        read_session(folder)
    msg = str(info.value)
    assert msg.startswith(f"{folder}: several files hold the gyroscope (")
    assert str(folder / "Gyroscope.csv") in msg and str(folder / "Gyroscope (2).csv") in msg
    assert "give the files one by one" in msg


def test_problems_in_a_file_name_the_file_line_and_column(tmp_path):
    t = 0.01 * np.arange(N)
    g = write(tmp_path / "gyro.csv", ["time,gx,gy,gz"] + [f"{ti:.2f},0,0,0" for ti in t[:5]] + ["0.05,0,abc,0"])
    a = write(tmp_path / "acc.csv", ["time,ax,ay,az"] + [f"{ti:.2f},0,0,9.8" for ti in t])
    with pytest.raises(RecordingError, match=f"^{g}:7:gy: not a number: 'abc'"):
        read_session([g, a])
    with pytest.raises(RecordingError, match="the file name says gyroscope but the columns hold the accelerometer"):
        read_session([write(tmp_path / "gyroscope_2.csv", ["time,ax,ay,az", "0,0,0,9.8"]), a])
    with pytest.raises(RecordingError, match="no such file"):
        read_session([tmp_path / "missing.csv", a])
    # in a zip archive, the file is named as a member of the archive
    archive = tmp_path / "export.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.write(g, "export/gyro.csv")
        zf.write(a, "export/acc.csv")
    with pytest.raises(RecordingError, match=f"^{archive}/gyro.csv:7:gy: not a number: 'abc'"):
        read_session(archive)


@examples(60)
@given(rate_ref=st.floats(20, 400), rate_other=st.floats(5, 400), offset=st.floats(-0.5, 0.5),
       slope=st.floats(-50, 50), start=st.floats(-1e3, 1e6))
def test_align_interpolates_a_ramp_exactly(rate_ref, rate_other, offset, slope, start):
    t_ref = start + np.arange(200) / rate_ref
    t = start + offset + np.arange(400) / rate_other
    values = np.column_stack([slope * (t - start), 2.0 - slope * (t - start)])
    try:
        al = align(t_ref, [(t, values)], names=["ref", "other"])
    except RecordingError as exc:
        # only where the spans do not share a reference sample
        lo, hi = max(t_ref[0], t[0]), min(t_ref[-1], t[-1])
        assert not np.any((t_ref >= lo) & (t_ref <= hi)), exc
        return
    kept = t_ref[al.start:al.stop]
    assert kept[0] >= t[0] and kept[-1] <= t[-1]
    assert al.dropped_before == al.start and al.dropped_after == len(t_ref) - al.stop
    assert al.start == 0 or t_ref[al.start - 1] < t[0]
    assert al.stop == len(t_ref) or t_ref[al.stop] > t[-1]
    expect = np.column_stack([slope * (kept - start), 2.0 - slope * (kept - start)])
    tol = 1e-9 * max(1.0, abs(slope)) * max(1.0, abs(start))
    np.testing.assert_allclose(al.values[0], expect, rtol=0, atol=tol)


@examples(15)
@given(rate_gyr=st.sampled_from([50, 100, 200, 400]), rate_acc=st.sampled_from([25, 50, 100, 200]),
       offset_ms=st.integers(-30, 30), acc_in_ms=st.booleans())
def test_files_at_random_rates_and_offsets_read_a_ramp_exactly(tmp_path_factory, rate_gyr, rate_acc, offset_ms,
                                                              acc_in_ms):
    folder = tmp_path_factory.mktemp("ramp")
    tg = 100.0 + np.arange(120) / rate_gyr
    ta = 100.0 + offset_ms / 1000 + np.arange(int(130 * rate_acc / rate_gyr) + 2) / rate_acc
    write(folder / "gyro.csv", ["time,gx,gy,gz"] + [f"{t!r},{v[0]!r},{v[1]!r},{v[2]!r}"
                                                   for t, v in zip(tg.tolist(), ramp(tg).tolist())])
    head, scale = ("time_ms", 1000.0) if acc_in_ms else ("time", 1.0)
    write(folder / "acc.csv", [f"{head},ax,ay,az"] + [f"{t * scale!r},{v[0]!r},{v[1]!r},{v[2]!r}"
                                                      for t, v in zip(ta.tolist(), (ramp(ta) + [0, 0, G]).tolist())])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpanWarning)
        rec = read_session(folder, gyr_unit="rad/s")        # a ramp: no motion to tell the unit by
    # a contiguous run of the gyroscope's stamps: all those inside the accelerometer's span (a stamp
    # on its edge may fall either side, by the rounding of the ms clock)
    i0 = int(np.searchsorted(tg, rec.t_s[0] - 1e-9))
    np.testing.assert_allclose(rec.t_s, tg[i0:i0 + len(rec)], rtol=0, atol=1e-9)
    assert not np.any((tg > ta[0] + 1e-9) & (tg < ta[-1] - 1e-9) & ~np.isin(tg, tg[i0:i0 + len(rec)]))
    assert rec.t_s[0] >= ta[0] - 1e-9 and rec.t_s[-1] <= ta[-1] + 1e-9
    np.testing.assert_allclose(rec.acc, ramp(rec.t_s) + [0, 0, G], rtol=0, atol=1e-9)
    assert rec.rate_hz == pytest.approx(rate_gyr)


def test_interpolate_keeps_sample_values_and_missing_ones():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    v = np.array([0.0, 10.0, np.nan, 30.0])
    out = interpolate([0.0, 0.5, 1.0, 1.5, 3.0], t, v)
    assert out[0] == 0.0 and out[1] == 5.0 and out[2] == 10.0 and math.isnan(out[3]) and out[4] == 30.0
    with pytest.raises(ValueError, match="strictly increasing"):
        align([0.0, 0.0, 1.0], [(t, v)])


# ---------------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------------


def test_cli_run_of_files_and_of_a_folder(tmp_path):
    folder, tg = phyphox_export(tmp_path / "phyphox")
    files = [folder / "Gyroscope.csv", folder / "Accelerometer.csv", folder / "Magnetometer.csv"]
    r = cli("run", *files, "-o", tmp_path / "files.csv")
    assert r.returncode == 0, r.stderr
    assert "dropped 1 of 60 gyroscope samples" in r.stderr
    r = cli("run", folder, "-o", tmp_path / "folder.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "files.csv").read_bytes() == (tmp_path / "folder.csv").read_bytes()
    est = read_orientation(tmp_path / "folder.csv")
    np.testing.assert_allclose(est["time_s"], tg[1:], atol=1e-9)


def test_cli_run_errors_in_terms_of_options(tmp_path):
    folder, _ = phyphox_export(tmp_path / "phyphox")
    # --gyr-unit and --acc-unit apply to the sensor's file; the other per-file options do not
    r = cli("run", folder, "--time-unit", "ms", "-o", tmp_path / "out.csv")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert r.stderr.startswith("coahrs: error: --time-unit: applies to one recording file")
    r = cli("run", folder / "Gyroscope.csv", folder / "Gyroscope.csv", "-o", tmp_path / "out.csv")
    assert r.returncode == 1 and "the same file is given twice" in r.stderr and r.stderr.startswith("coahrs: error:")
    t = 0.01 * np.arange(N)
    g = write(tmp_path / "gyro.csv", ["time,gx,gy,gz"] + [f"{ti:.2f},0,0,0" for ti in t])
    a = write(tmp_path / "acc.csv", ["time,ax,ay,az"] + [f"{ti + 100:.2f},0,0,9.8" for ti in t])
    r = cli("run", g, a, "-o", tmp_path / "out.csv")
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "do not overlap in time" in r.stderr
    r = cli("run", g, a, "-o", g)
    assert r.returncode == 2 and "the output would replace an input" in r.stderr
    assert not (tmp_path / "out.csv").exists()
    # one file: as before
    r = cli("run", folder / "Gyroscope.csv", "-o", tmp_path / "out.csv")
    assert r.returncode == 1 and "holds one sensor only" in r.stderr


# ---------------------------------------------------------------------------------------------
# Units: checked by the data once the files are on one time base, as for a single file
# ---------------------------------------------------------------------------------------------

GYR = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
ACC = {"m/s2": 1.0, "g": G, "mg": G * 1e-3}
#: The units each vendor's layout declares (in its column names, or fixed by Sensor Logger's docs).
DECLARED = {"phyphox": ("rad/s", "m/s2"), "Sensor Logger": ("rad/s", "m/s2"), "MetaWear": ("deg/s", "g")}


def marg(seed=1, duration_s=10.0, rate_hz=100.0, kind="random", max_rate_dps=5.0):
    from coahrs import sim

    kw = {"max_rate_dps": max_rate_dps} if kind == "random" else {}
    return sim.make_recording(kind, duration_s=duration_s, rate_hz=rate_hz, seed=seed, **kw)


def sim_export(folder, m, layout, gyr_unit=None, acc_unit=None, names=("gx", "ax")):
    """The simulated recording ``m`` as per-sensor files in ``layout``'s headers (the gyroscope at
    the full rate, the accelerometer at half of it, the field, 50 µT, at a quarter), the data in
    ``gyr_unit``/``acc_unit`` (default: the layout's own).  ``layout="CSV"``: headers
    ``time,<names>`` with x, y, z (``gx``: no unit; ``gyr_x_deg_s``: one)."""
    folder.mkdir(exist_ok=True)
    own = DECLARED.get(layout, ("rad/s", "m/s2"))
    gyr_unit, acc_unit = gyr_unit or own[0], acc_unit or own[1]
    streams = {"gyr": (m.t_s, m.gyr / GYR[gyr_unit]), "acc": (m.t_s[::2], m.acc[::2] / ACC[acc_unit]),
               "mag": (m.t_s[::4], m.mag[::4] * 100.0)}
    title = {"gyr": "Gyroscope", "acc": "Accelerometer", "mag": "Magnetometer"}
    paths = {}
    for s, (t, v) in streams.items():
        if layout == "phyphox":
            words, unit = {"gyr": ("Gyroscope", "rad/s"), "acc": ("Acceleration", "m/s^2"),
                           "mag": ("Magnetic Field", "µT")}[s]
            head, cols, name = ["Time (s)"] + [f"{words} {a} ({unit})" for a in "xyz"], [t, v], f"{title[s]}.csv"
        elif layout == "Sensor Logger":
            stamps = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
            head = ["time", "seconds_elapsed", "z", "y", "x"]
            cols, name = [stamps, t, v[:, ::-1]], {"acc": "TotalAcceleration.csv"}.get(s, f"{title[s]}.csv")
        elif layout == "MetaWear":
            unit = {"gyr": "deg/s", "acc": "g", "mag": "T"}[s]
            v = v * 1e-6 if s == "mag" else v
            head = ["epoch (ms)", "elapsed (s)"] + [f"{a}-axis ({unit})" for a in "xyz"]
            cols, name = [1_547_473_786_995 + np.round(t * 1e3), t, v], f"MetaWear_C42732BE255C_{title[s]}_1.4.4.csv"
        else:
            stem = {"gyr": names[0], "acc": names[1], "mag": "mx"}[s]
            axes = [stem.replace("x", a, 1) if "_x" in stem else stem[0] + a for a in "xyz"] if s != "mag" \
                else ["mx", "my", "mz"]
            head, cols, name = ["time"] + axes, [t, v], f"{title[s].lower()}.csv"
        table = np.column_stack(cols)
        fmt = ["%d"] + ["%.9g"] * (table.shape[1] - 1) if layout in ("Sensor Logger", "MetaWear") else "%.9g"
        np.savetxt(folder / name, table, delimiter=",", header=",".join(head), comments="", fmt=fmt)
        paths[s] = folder / name
    return paths


@pytest.mark.parametrize("layout", list(DECLARED))
def test_a_vendor_layout_declares_the_units_and_the_data_confirm_them(tmp_path, layout):
    m = marg()
    paths = sim_export(tmp_path / "ok", m, layout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpanWarning)
        warnings.simplefilter("error", UnitWarning)
        rec = read_session(tmp_path / "ok")
    source = "Sensor Logger" if layout == "Sensor Logger" else "column name"
    for s, unit in zip(("gyr", "acc"), DECLARED[layout]):
        e = rec.unit_evidence[s]
        assert (e["file_unit"], e["source"], e["shown"]) == (unit, source, unit), e
    assert rec.unit_evidence["mag"]["shown"] == "uT" and "gravity turned" in rec.unit_evidence["gyr"]["evidence"]
    assert rec.format == f"{layout} session" and rec.rate_from == "time stamps"
    # all the files start together: the common span keeps the gyroscope's first samples
    np.testing.assert_allclose(rec.gyr, m.gyr[:len(rec)], rtol=1e-6, atol=1e-6)
    assert sorted(paths) == ["acc", "gyr", "mag"]


@pytest.mark.parametrize("layout, sensor, data_unit", [("phyphox", "gyr", "deg/s"), ("MetaWear", "gyr", "rad/s"),
                                                       ("Sensor Logger", "acc", "g"), ("MetaWear", "acc", "m/s2")])
def test_a_declared_unit_the_data_contradict_is_refused_with_the_evidence(tmp_path, layout, sensor, data_unit):
    m = marg()
    paths = sim_export(tmp_path / "wrong", m, layout, **{f"{sensor}_unit": data_unit})
    said = DECLARED[layout][sensor == "acc"]
    source = "Sensor Logger" if layout == "Sensor Logger" else "column name"
    title = {"gyr": "gyroscope", "acc": "accelerometer"}[sensor]
    evidence = "gravity turned" if sensor == "gyr" else "the accelerometer norm at rest"
    refusal = (f"^{re.escape(str(paths[sensor]))}: the {title} is in {re.escape(said)} \\({source}\\), but the data "
               f"say {re.escape(data_unit)}: {evidence}.*; pass {sensor}_unit='{re.escape(data_unit)}'$")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpanWarning)
        with pytest.raises(RecordingError, match=refusal) as info:
            read_session(tmp_path / "wrong")
        assert info.value.option == (f"{sensor}_unit", data_unit)
        # the option it names is trusted: the file's samples read in that unit
        rec = read_session(sorted(paths.values()), **{f"{sensor}_unit": data_unit})
    assert rec.unit_evidence[sensor]["source"] == "option" and rec.unit_evidence[sensor]["file_unit"] == data_unit
    np.testing.assert_allclose(rec.gyr, m.gyr[:len(rec)], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.median(np.linalg.norm(rec.acc, axis=1)), G, rtol=0.02)


def test_a_declared_unit_in_a_zip_archive_is_refused_naming_the_member(tmp_path):
    m = marg()
    paths = sim_export(tmp_path / "export", m, "Sensor Logger", gyr_unit="deg/s")
    archive = tmp_path / "export.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for p in paths.values():
            zf.write(p, f"export/{p.name}")
    with pytest.raises(RecordingError, match=f"^{re.escape(str(archive))}/Gyroscope.csv: the gyroscope is in rad/s "
                                             r"\(Sensor Logger\), but the data say deg/s"):
        read_session(archive)
    ins = inspect_session(archive)
    assert [p.option for p in ins.problems] == [("gyr_unit", "deg/s")]
    assert [f["path"] for f in ins.files] == [f"{archive}/{n}" for n in
                                              ("Gyroscope.csv", "TotalAcceleration.csv", "Magnetometer.csv")]


@pytest.mark.parametrize("gyr_unit, acc_unit", [("deg/s", "g"), ("rad/s", "m/s2"), ("mrad/s", "g"),
                                                ("deg/s", "m/s2")])
def test_undeclared_units_are_inferred_and_stated(tmp_path, gyr_unit, acc_unit):
    m = marg()
    sim_export(tmp_path / "plain", m, "CSV", gyr_unit=gyr_unit, acc_unit=acc_unit)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitWarning)
        rec = read_session(tmp_path / "plain")
    assert {s: (e["file_unit"], e["source"]) for s, e in rec.unit_evidence.items() if s != "mag"} == \
        {"gyr": (gyr_unit, "inferred"), "acc": (acc_unit, "inferred")}
    assert rec.unit_evidence["mag"]["shown"] == "uT"
    np.testing.assert_allclose(rec.gyr, m.gyr[:len(rec)], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rec.acc[::2], m.acc[:len(rec):2], rtol=1e-6, atol=1e-6)
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "unknown"}


def test_an_undeclared_unit_the_data_do_not_tell_is_refused_naming_the_option(tmp_path):
    from coahrs import sim

    still = sim.make_recording("static", duration_s=5.0, rate_hz=100.0, seed=3)    # no turning to go by
    paths = sim_export(tmp_path / "still", still, "CSV")
    refusal = (f"^{re.escape(str(paths['gyr']))}: cannot tell the gyroscope's unit \\(rad/s, deg/s or mrad/s\\), "
               f"which neither the file nor an option declares: gravity turned .*; pass gyr_unit='deg/s'$")
    with pytest.raises(RecordingError, match=refusal) as info:
        read_session(tmp_path / "still")
    assert info.value.option == ("gyr_unit", "deg/s")
    rec = read_session(tmp_path / "still", gyr_unit="rad/s")
    assert rec.unit_evidence["gyr"]["source"] == "option" and rec.unit_evidence["acc"]["source"] == "inferred"
    np.testing.assert_allclose(rec.gyr, still.gyr[:len(rec)], rtol=1e-6, atol=1e-9)
    # a unit in the column name is declared: not refused for want of evidence
    declared = sim_export(tmp_path / "named", still, "CSV", names=("gyr_x_rad_s", "ax"))
    assert read_session(list(declared.values())).unit_evidence["gyr"]["source"] == "column name"


def test_an_option_the_data_contradict_warns_and_is_used(tmp_path):
    m = marg()
    sim_export(tmp_path / "plain", m, "CSV", gyr_unit="rad/s")
    with pytest.warns(UnitWarning, match=r"gyroscope.csv: the gyroscope is in deg/s \(option\), but the data say "
                                         r"rad/s.*; pass gyr_unit='rad/s'$"):
        rec = read_session(tmp_path / "plain", gyr_unit="deg/s")
    np.testing.assert_allclose(rec.gyr, m.gyr[:len(rec)] * math.pi / 180.0, rtol=1e-6, atol=1e-12)
    with pytest.raises(ValueError, match="gyr_unit"):
        read_session(tmp_path / "plain", gyr_unit="furlong/s")


def test_inspect_session_shows_the_files_the_time_base_and_the_units(tmp_path):
    folder, tg = phyphox_export(tmp_path / "phyphox")
    ins = inspect_session(folder)
    assert ins.format == "phyphox session" and ins.samples == N - 1 and ins.rate_hz == pytest.approx(100.0)
    assert [(Path(f["path"]).name, f["sensors"], f["layout"]) for f in ins.files] == [
        ("Gyroscope.csv", ["gyr"], "phyphox"), ("Accelerometer.csv", ["acc"], "phyphox"),
        ("Magnetometer.csv", ["mag"], "phyphox")]
    assert [round(f["rate_hz"]) for f in ins.files] == [100, 50, 20]
    assert ins.files[1]["columns"]["acc_x"] == "Acceleration x (m/s^2)"
    tb = ins.timebase
    assert (tb["dropped_before"], tb["dropped_after"], tb["samples"]) == (1, 0, N - 1)
    assert tb["start_s"] == pytest.approx(tg[1]) and tb["reference"] == str(folder / "Gyroscope.csv")
    assert ins.units["gyr"]["source"] == "column name" and not ins.problems
    assert [type(w) for w in ins.warnings] == [SpanWarning]
    text = ins.text()
    assert f"{folder}: format phyphox session, {N - 1} samples" in text
    assert f"  file: {folder / 'Gyroscope.csv'} (phyphox): gyroscope, {N} samples, 100 Hz, 0.000 s to 0.590 s" in text
    assert "  time base: the gyroscope's stamps" in text and "dropped 1 before and 0 after" in text
    assert "  gyroscope: rad/s (column name); gravity turned" in text
    d = json.loads(json.dumps(ins.to_dict()))
    assert d["timebase"]["dropped_before"] == 1 and d["files"][2]["sensors"] == ["mag"]
    with pytest.warns(SpanWarning):
        assert ins.line() == line_of(read_session(folder))      # the line coahrs run prints
    # a problem stops nothing: it is shown
    t = 0.01 * np.arange(N)
    g = write(tmp_path / "gyro.csv", ["time,gx,gy,gz"] + [f"{ti:.2f},0,0,0" for ti in t])
    a = write(tmp_path / "acc.csv", ["time,ax,ay,az"] + [f"{ti + 100:.2f},0,0,9.8" for ti in t])
    bad = inspect_session([g, a])
    assert bad.samples == 0 and "do not overlap in time" in str(bad.problems[0]) and len(bad.files) == 2


def test_cli_run_and_inspect_of_sessions_with_units(tmp_path):
    m = marg()
    paths = sim_export(tmp_path / "plain", m, "CSV", gyr_unit="deg/s", acc_unit="g")
    line = "CSV session, 100 Hz (time stamps), gyr deg/s (inferred), acc g (inferred), mag unknown (unknown)"
    r = cli("run", tmp_path / "plain", "-o", tmp_path / "folder.csv")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == f"{tmp_path / 'plain'}: {line}"
    r = cli("inspect", tmp_path / "plain")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0].startswith(f"{tmp_path / 'plain'}: format CSV session, {len(m)} samples")
    assert "  gyroscope: deg/s (inferred); gravity turned" in r.stdout and "  file: " in r.stdout
    files = [paths["gyr"], paths["acc"], paths["mag"]]
    r = cli("inspect", *files, "--json")
    assert r.returncode == 0, r.stderr
    (d,) = json.loads(r.stdout)
    assert d["format"] == "CSV session" and [f["sensors"] for f in d["files"]] == [["gyr"], ["acc"], ["mag"]]
    assert d["units"]["acc"]["file_unit"] == "g" and d["timebase"]["samples"] == len(m)
    # the option, trusted
    r = cli("run", *files, "--gyr-unit", "deg/s", "--acc-unit", "g", "-o", tmp_path / "told.csv")
    assert r.returncode == 0, r.stderr
    assert "gyr deg/s (option), acc g (option)" in r.stdout.splitlines()[0]
    assert (tmp_path / "folder.csv").read_bytes() == (tmp_path / "told.csv").read_bytes()
    # a declared unit the data contradict: one error line in terms of the CLI's options, nothing written
    sim_export(tmp_path / "wrong", m, "MetaWear", gyr_unit="rad/s")
    r = cli("run", tmp_path / "wrong", "-o", tmp_path / "out.csv")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "warning:" not in ln]
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0].startswith("coahrs: error: ") and "Gyroscope_1.4.4.csv: the gyroscope is in deg/s (column name)" \
        in lines[0] and lines[0].endswith("; pass --gyr-unit rad/s")
    assert not (tmp_path / "out.csv").exists()
    r = cli("inspect", tmp_path / "wrong")
    assert r.returncode == 1 and "  problem: " in r.stdout and "pass --gyr-unit rad/s" in r.stdout
    r = cli("inspect", tmp_path / "wrong", "--json")
    assert r.returncode == 1 and json.loads(r.stdout)[0]["problems"][0]["option"] == ["gyr_unit", "rad/s"]
    # the per-file options that a session does not take
    r = cli("inspect", tmp_path / "wrong", "--time-unit", "ms")
    assert r.returncode == 2 and r.stderr.startswith("coahrs: error: --time-unit: applies to one recording file")


@given(seed=st.integers(0, 10_000), true=st.sampled_from(list(GYR)), said=st.sampled_from(list(GYR) + [None]),
       acc_true=st.sampled_from(["m/s2", "g"]), acc_said=st.sampled_from(["m/s2", "g", None]),
       kind=st.sampled_from(["random", "human", "robot"]), max_rate=st.sampled_from([3.0, 30.0, 300.0]))
@examples(10)
def test_no_wrong_unit_runs_silently_in_a_session(tmp_path_factory, seed, true, said, acc_true, acc_said, kind,
                                                  max_rate):
    m = marg(seed, duration_s=8.0, kind=kind, max_rate_dps=max_rate)
    suffix = {"rad/s": "_rad_s", "deg/s": "_deg_s", "mrad/s": "_mrad_s", "m/s2": "_m_s2", "g": "_g", None: ""}
    names = ("gyr_x" + suffix[said], "acc_x" + suffix[acc_said])
    folder = tmp_path_factory.mktemp("units")
    sim_export(folder, m, "CSV", gyr_unit=true, acc_unit=acc_true, names=names)
    wrong = (said not in (None, true)) or (acc_said not in (None, acc_true))
    try:
        rec = read_session(folder)
    except RecordingError as exc:
        assert wrong or "cannot tell" in str(exc), exc
        return
    assert not wrong, rec.unit_evidence
    np.testing.assert_allclose(rec.gyr, m.gyr[:len(rec)], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rec.acc[::2], m.acc[:len(rec):2], rtol=1e-6, atol=1e-6)
