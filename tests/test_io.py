"""coahrs.io: readers and writers of recordings and orientation files.

Every file is made by the test in ``tmp_path``: generic CSV/TSV in several dialects, realistic
Xsens MT Manager exports (with their ``//`` header block), BROAD-style HDF5, Parquet and npz.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import re
import tempfile
import warnings
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, strategies as st
from profiles import examples

import coahrs.io as cio
from coahrs.io import assembly, orientation_writer
from coahrs.frames import euler_from_quat, quat_from_euler
from coahrs.sim import make_recording
from coahrs.io import (
    ORIENTATION_COLUMNS,
    OrientationWriter,
    Recording,
    RecordingError,
    UnitWarning,
    example_recording,
    iter_recording,
    read_broad,
    read_npz,
    read_orientation,
    read_recording,
    write_npz,
    write_orientation,
    write_recording,
)

G = 9.80665


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def imu(n=40, rate=100.0, seed=0):
    """A physically consistent IMU recording of ``n`` samples (:mod:`coahrs.sim`: a random smooth
    rotation with MTi-like noise): gyro (rad/s), specific force (m/s²), field (µT) and the true
    attitude (quaternions, w ≥ 0).  From about 30 samples at 100 Hz the data tell their units
    (:mod:`coahrs.io.units`); shorter fixtures declare theirs (unit in the names or an option),
    as an undeclared unit the data do not tell is refused.
    """
    m = make_recording("random", duration_s=n / rate, rate_hz=rate, seed=seed, field_norm=48.0, max_rate_dps=150.0)
    q = m.quat[:n].copy()
    q[q[:, 0] < 0] *= -1
    return np.arange(n) / rate, m.gyr[:n].copy(), m.acc[:n].copy(), m.mag[:n].copy(), q


def unphysical_imu(n=40, rate=100.0, seed=0):
    """Random numbers in an IMU's ranges that no physics relates (gravity does not turn as the
    gyroscope says): data that do not tell the gyroscope's unit."""
    rng = np.random.default_rng(seed)
    gyr = rng.normal(0.0, 0.5, size=(n, 3))
    acc = np.array([0.0, 0.0, G]) + rng.normal(0.0, 0.2, size=(n, 3))
    return np.arange(n) / rate, gyr, acc


def write_text(path, header, rows, sep=",", fmt="{:.17g}", pre=()):
    lines = list(pre) + [sep.join(header)]
    for row in rows:
        lines.append(sep.join(fmt.format(v) if isinstance(v, (float, np.floating)) else str(v) for v in row))
    Path(path).write_text("\n".join(lines) + "\n")
    return path


def concat(chunks):
    """Join iter_recording chunks (gaps shifted by the chunk offsets)."""
    chunks = list(chunks)
    assert chunks, "no chunks"
    first = chunks[0]

    def cat(key):
        vals = [getattr(c, key) for c in chunks]
        assert all((v is None) == (vals[0] is None) for v in vals)
        return None if vals[0] is None else np.concatenate(vals)

    gaps, off = [], 0
    for c in chunks:
        gaps += [(i + off, dt) for i, dt in c.gaps]
        off += len(c)
    for c in chunks:
        assert c.rate_hz == first.rate_hz and c.units == first.units and c.name == first.name
        assert c.reference_frame == first.reference_frame and c.source == first.source
        assert sorted(c.extra) == sorted(first.extra)
    return Recording(gyr=cat("gyr"), acc=cat("acc"), mag=cat("mag"), rate_hz=first.rate_hz,
                     reference=cat("reference"), reference_frame=first.reference_frame, mask=cat("mask"),
                     name=first.name, extra={k: np.concatenate([c.extra[k] for c in chunks]) for k in first.extra},
                     t_s=cat("t_s"), units=first.units, source=first.source, gaps=gaps)


def assert_same(a: Recording, b: Recording, *, source=True):
    for key in ("gyr", "acc", "mag", "reference", "mask", "t_s"):
        va, vb = getattr(a, key), getattr(b, key)
        assert (va is None) == (vb is None), key
        if va is not None:
            assert va.dtype == vb.dtype, key
            np.testing.assert_array_equal(va, vb, err_msg=key)
    assert sorted(a.extra) == sorted(b.extra)
    for k in a.extra:
        assert a.extra[k].dtype == b.extra[k].dtype, k
        np.testing.assert_array_equal(a.extra[k], b.extra[k], err_msg=k)
    assert a.rate_hz == b.rate_hz
    assert a.reference_frame == b.reference_frame
    assert a.name == b.name
    assert a.units == b.units
    assert a.gaps == b.gaps
    if source:
        assert a.source == b.source


@pytest.fixture(autouse=True)
def _unit_warnings_are_errors():
    """A UnitWarning that a test does not expect fails it."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitWarning)
        yield


# ---------------------------------------------------------------------------------------------
# Fixtures: files
# ---------------------------------------------------------------------------------------------


XSENS_HEADER_OLD = [
    "// Start Time: Unknown",
    "// Update Rate: 100.0Hz",
    "// Filter Profile: human (46.1)",
    "// Scenario: \"human\"",
    "// Firmware Version: 4.0.2",
    "// Option Flags: AHS Disabled, In-Run Compass Calibration Disabled",
    "// Hardware ID: 00B4A1B2",
]

XSENS_HEADER_NEW = [
    "// General information: ",
    "//  MT Manager version: 2022.2.0 ",
    "//  XDA version: 2022.2.0 build 7381 rev 124627 built on 2023-07-19",
    "// Device information: ",
    "//  DeviceId: 00B42D4F",
    "//  ProductCode: MTW2-3A7G6",
    "//  Firmware Version: 4.4.0",
    "//  Hardware Version: 1.1.0",
    "// Device settings: ",
    "//  Filter Profile: human(46.1)",
    "//  Option Flags: Orientation Smoother Disabled, Position/Velocity Smoother Disabled, "
    "Continuous Zero Rotation Update Disabled, AHS Disabled, ICC Disabled",
    "// Coordinate system: NED",
]

XSENS_COLUMNS = ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z",
                 "Mag_X", "Mag_Y", "Mag_Z", "Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"]


def xsens_export(path, n=60, *, header=XSENS_HEADER_OLD, sep="\t", packet0=65500, stf0=2**32 - 2000,
                 stf_step=100, drop=(), quat_names=("Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"), stf=True,
                 seed=1):
    """A realistic MT Manager export at 100 Hz whose counters both wrap around."""
    _, gyr, acc, mag, q = imu(n, seed=seed)
    mag = mag / 50.0                                   # arbitrary units, normalised to the factory field
    keep = [i for i in range(n) if i not in set(drop)]
    packet = (packet0 + np.arange(n)) % 65536
    ticks = (stf0 + stf_step * np.arange(n)) % 2**32
    cols = list(XSENS_COLUMNS[:11]) + list(quat_names)
    if not stf:
        cols.remove("SampleTimeFine")
    rows = []
    for i in keep:
        row = [f"{packet[i]:d}"] + ([f"{ticks[i]:d}"] if stf else [])
        row += [f"{v:.6f}" for v in (*acc[i], *gyr[i], *mag[i], *q[i])]
        rows.append(row)
    write_text(path, cols, rows, sep=sep, pre=header)
    return dict(gyr=gyr[keep], acc=acc[keep], mag=mag[keep], q=q[keep], packet=packet[keep], ticks=ticks[keep])


def broad_file(path, n=50, rate=285.7, *, missing=()):
    _, gyr, acc, mag, q = imu(n, seed=2)
    with h5py.File(path, "w") as f:
        for key, value in (("imu_gyr", gyr), ("imu_acc", acc), ("imu_mag", mag), ("opt_quat", q),
                           ("movement", np.arange(n) % 3 == 0), ("opt_pos", np.ones((n, 3)))):
            if key not in missing:
                f[key] = value
        if "sampling_rate" not in missing:
            f.attrs["sampling_rate"] = rate
    return path


# ---------------------------------------------------------------------------------------------
# Generic CSV
# ---------------------------------------------------------------------------------------------


def test_csv_columns_units_and_time_from_the_names(tmp_path):
    t, gyr, acc, mag, q = imu(30)
    header = ["timestamp_ms", "gyr_x_deg_s", "gyr_y_deg_s", "gyr_z_deg_s", "acc_x_g", "acc_y_g", "acc_z_g",
              "mag_x_uT", "mag_y_uT", "mag_z_uT", "q0", "q1", "q2", "q3", "temperature"]
    rows = [[t[i] * 1e3, *np.degrees(gyr[i]), *(acc[i] / G), *mag[i], *q[i], 21.5] for i in range(30)]
    rec = read_recording(write_text(tmp_path / "data.csv", header, rows))
    np.testing.assert_allclose(rec.gyr, gyr, rtol=1e-12)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    np.testing.assert_allclose(rec.mag, mag, rtol=1e-15)
    np.testing.assert_allclose(rec.reference, q, rtol=1e-15)
    np.testing.assert_allclose(rec.t_s, t, rtol=1e-12)
    assert rec.rate_hz == pytest.approx(100.0)
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    assert rec.reference_frame == "ENU" and rec.mask is None and rec.gaps == []
    assert list(rec.extra) == ["temperature"] and np.all(rec.extra["temperature"] == 21.5)
    assert rec.name == "data" and rec.source == str(tmp_path / "data.csv")
    assert rec.gyr.dtype == np.float64 and rec.gyr.flags.c_contiguous
    np.testing.assert_allclose(rec.dt_s(), 0.01, rtol=1e-9)


NAME_STYLES = {
    "snake": (["time", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z"]),
    "xsens-like": (["Time", "Gyr_X", "Gyr_Y", "Gyr_Z", "Acc_X", "Acc_Y", "Acc_Z", "Mag_X", "Mag_Y", "Mag_Z"]),
    "short": (["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"]),
    "camel": (["TimeStamp", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ", "MagX", "MagY", "MagZ"]),
    "long": (["time_s", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "magn_x", "magn_y", "magn_z"]),
    "omega": (["t", "wx", "wy", "wz", "ax", "ay", "az", "mx", "my", "mz"]),
    "spaced": (["Time (s)", "Gyro X", "Gyro Y", "Gyro Z", "Accel X", "Accel Y", "Accel Z", "Mag X", "Mag Y",
                "Mag Z"]),
}


@pytest.mark.parametrize("style", sorted(NAME_STYLES))
@pytest.mark.parametrize("sep", [",", ";", "\t", " "], ids=["comma", "semicolon", "tab", "space"])
def test_csv_dialects_and_name_styles(tmp_path, style, sep):
    header = NAME_STYLES[style]
    if sep == " ":
        header = [h.replace(" ", "_") for h in header]
    t, gyr, acc, mag, _ = imu(40)                 # 0.4 s of rotation: the data tell rad/s and m/s² (no unit names)
    rows = [[t[i], *gyr[i], *acc[i], *mag[i]] for i in range(40)]
    rec = read_recording(write_text(tmp_path / "d.txt", header, rows, sep=sep))
    np.testing.assert_array_equal(rec.gyr, gyr)
    np.testing.assert_array_equal(rec.acc, acc)
    np.testing.assert_array_equal(rec.mag, mag)
    np.testing.assert_array_equal(rec.t_s, t)
    assert rec.extra == {}


def test_csv_semicolon_with_decimal_comma_comments_and_blank_lines(tmp_path):
    p = tmp_path / "eu.csv"
    p.write_text("# exported by some logger\n# second comment\n"
                 "zeit;time;gyr_x;gyr_y;gyr_z;acc_x;acc_y;acc_z\n"
                 "1;0,00;0,5;0;0;0;0;9,81\n\n"
                 "2;0,01;0,25;0;0;0;0;9,8\n"
                 "3;0,02;0;0;0;0;0;9,79\n\n\n")
    rec = read_recording(p, gyr_unit="rad/s", acc_unit="m/s2")     # three rows: too few to tell the units
    np.testing.assert_array_equal(rec.gyr[:, 0], [0.5, 0.25, 0.0])
    np.testing.assert_array_equal(rec.acc[:, 2], [9.81, 9.8, 9.79])
    np.testing.assert_array_equal(rec.t_s, [0.0, 0.01, 0.02])
    assert rec.mag is None and rec.reference is None
    np.testing.assert_array_equal(rec.extra["zeit"], [1.0, 2.0, 3.0])


def test_csv_units_in_brackets(tmp_path):
    t, gyr, acc, _, _ = imu(10)
    header = ["time [ms]", "gyr_x [deg/s]", "gyr_y [deg/s]", "gyr_z [deg/s]", "acc_x [g]", "acc_y [g]", "acc_z [g]"]
    rows = [[t[i] * 1e3, *np.degrees(gyr[i]), *(acc[i] / G)] for i in range(10)]
    rec = read_recording(write_text(tmp_path / "b.csv", header, rows))
    np.testing.assert_allclose(rec.gyr, gyr, rtol=1e-12)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    np.testing.assert_allclose(rec.t_s, t, rtol=1e-12)


def test_latin1_file_with_degree_signs(tmp_path):
    t, gyr, acc, _, _ = imu(6)
    header = ["Zeit [s]", "Gyro X [°/s]", "Gyro Y [°/s]", "Gyro Z [°/s]", "Acc X [m/s²]", "Acc Y [m/s²]",
              "Acc Z [m/s²]"]
    lines = [";".join(header)] + [";".join(f"{v:.9f}".replace(".", ",") for v in (t[i], *np.degrees(gyr[i]), *acc[i]))
                                  for i in range(6)]
    p = tmp_path / "latin1.csv"
    p.write_bytes(("\n".join(lines) + "\n").encode("latin-1"))
    with pytest.raises(RecordingError, match=r"no time column|no gyroscope"):   # "Zeit" is not a time name
        read_recording(p)
    rec = read_recording(p, columns={"time": "Zeit [s]"})
    np.testing.assert_allclose(rec.gyr, gyr, atol=1e-9)
    np.testing.assert_allclose(rec.acc, acc, atol=1e-9)
    np.testing.assert_allclose(rec.t_s, t, atol=1e-9)


def test_incomplete_quaternion_names_the_missing_part(tmp_path):
    p = write_text(tmp_path / "q.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az", "q1", "q2", "q3", "q4"],
                   [[0, 1, 2, 3, 4, 5, 6, 1, 0, 0, 0]])
    with pytest.raises(RecordingError, match=r"q\.csv: incomplete reference quaternion: found q1, q2, q3 but "
                                             r"nothing for quat_w; pass columns=\{'quat_w'"):
        read_recording(p, rate_hz=10)
    cols = {"quat_w": "q1", "quat_x": "q2", "quat_y": "q3", "quat_z": "q4"}
    one_row = {"rate_hz": 10, "gyr_unit": "rad/s", "acc_unit": "m/s2"}     # one row: too few to tell the units
    np.testing.assert_array_equal(read_recording(p, columns=cols, **one_row).reference, [[1, 0, 0, 0]])


@pytest.mark.parametrize("name,unit,scale", [("time_us", None, 1e-6), ("timestamp_ns", None, 1e-9),
                                             ("t", "ms", 1e-3), ("time_ms", "s", 1.0)])
def test_time_units(tmp_path, name, unit, scale):
    raw = np.array([0.0, 1.0, 2.0, 3.0, 5.0]) * 0.01 / scale
    rows = [[v, 0.1, 0.0, 0.0, 0.0, 0.0, G] for v in raw]
    p = write_text(tmp_path / "t.csv", [name, "gx", "gy", "gz", "ax", "ay", "az"], rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnitWarning)       # time_ms read as s has 10-s steps
        rec = read_recording(p, time_unit=unit, gyr_unit="rad/s", acc_unit="m/s2")    # 5 rows: too few to tell
    np.testing.assert_allclose(rec.t_s, raw * scale, rtol=1e-12)
    assert rec.rate_hz == pytest.approx(1.0 / (0.01 / scale * scale))


def test_time_in_ms_without_a_unit_gives_a_warning(tmp_path):
    rows = [[10.0 * i, 0.1, 0.0, 0.0, 0.0, 0.0, G] for i in range(10)]
    p = write_text(tmp_path / "ms.csv", ["timestamp", "gx", "gy", "gz", "ax", "ay", "az"], rows)
    sensors = {"gyr_unit": "rad/s", "acc_unit": "m/s2"}               # 10 rows: too few to tell
    with pytest.warns(UnitWarning, match=r"ms\.csv: the median time step is 10 s.*; pass time_unit='ms'$"):
        read_recording(p, **sensors)
    rec = read_recording(p, time_unit="ms", **sensors)
    assert rec.rate_hz == pytest.approx(100.0)


def test_columns_option_overrides_detection(tmp_path):
    t, gyr, acc, mag, q = imu(40)
    header = ["clock", "c1", "c2", "c3", "c4", "c5", "c6", "gx", "gy", "gz"]
    rows = [[t[i], *gyr[i], *acc[i], 0.0, 0.0, 0.0] for i in range(40)]
    p = write_text(tmp_path / "odd.csv", header, rows)
    with pytest.raises(RecordingError, match=r"odd\.csv: incomplete|odd\.csv: no accelerometer columns"):
        read_recording(p)
    cols = {"time": "clock", "gyr_x": "c1", "gyr_y": "c2", "gyr_z": "c3", "acc_x": "c4", "acc_y": "c5",
            "acc_z": "c6"}
    rec = read_recording(p, columns=cols)
    np.testing.assert_array_equal(rec.gyr, gyr)
    np.testing.assert_array_equal(rec.acc, acc)
    np.testing.assert_array_equal(rec.t_s, t)
    assert sorted(rec.extra) == ["gx", "gy", "gz"]          # detected names lose to the explicit mapping
    with pytest.raises(RecordingError, match=r"odd\.csv: column 'nope' \(given for acc_x\) is not in the file"):
        read_recording(p, columns={**cols, "acc_x": "nope"})
    with pytest.raises(ValueError, match="unknown role"):
        read_recording(p, columns={"gyro": "c1"})


def test_explicit_unit_options_convert_and_override_the_names(tmp_path):
    t, gyr, acc, _, _ = imu(10)
    rows = [[t[i], *np.degrees(gyr[i]), *(acc[i] / G)] for i in range(10)]
    plain = write_text(tmp_path / "plain.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az"], rows)
    rec = read_recording(plain, gyr_unit="deg/s", acc_unit="g")
    np.testing.assert_allclose(rec.gyr, gyr, rtol=1e-12)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    # a wrong suffix in the names, corrected by the options
    rows = [[t[i], *gyr[i], *acc[i]] for i in range(10)]
    named = write_text(tmp_path / "named.csv", ["t", "gx_dps", "gy_dps", "gz_dps", "ax_g", "ay_g", "az_g"], rows)
    rec = read_recording(named, gyr_unit="rad/s", acc_unit="m/s2")
    np.testing.assert_array_equal(rec.gyr, gyr)
    np.testing.assert_array_equal(rec.acc, acc)
    with pytest.raises(ValueError, match="gyr_unit must be one of"):
        read_recording(plain, gyr_unit="rpm")
    with pytest.raises(ValueError, match="acc_unit must be one of"):
        read_recording(plain, acc_unit="ft/s2")


def test_no_time_column_needs_a_rate(tmp_path):
    _, gyr, acc, _, _ = imu(5)
    p = write_text(tmp_path / "nt.csv", ["gx", "gy", "gz", "ax", "ay", "az"],
                   [[*gyr[i], *acc[i]] for i in range(5)])
    with pytest.raises(RecordingError, match=r"nt\.csv: no time column .* pass rate_hz"):
        read_recording(p)
    rec = read_recording(p, rate_hz=50, gyr_unit="rad/s", acc_unit="m/s2")    # 5 rows: too few to tell the units
    assert rec.rate_hz == 50.0 and rec.t_s is None and rec.dt_s() is None and rec.gaps == []
    assert rec.duration_s == pytest.approx(0.1)


# ---------------------------------------------------------------------------------------------
# Bad files
# ---------------------------------------------------------------------------------------------


def test_missing_gyroscope_or_accelerometer_names_what_was_looked_for(tmp_path):
    p = write_text(tmp_path / "data.csv", ["a", "b", "c"], [[1, 2, 3]])
    with pytest.raises(RecordingError, match=re.escape(f"{p}: no gyroscope columns found (looked for gyr_x/Gyr_X/")
                       + r".*found: a, b, c\)"):
        read_recording(p)
    p = write_text(tmp_path / "noacc.csv", ["t", "gx", "gy", "gz", "x"], [[0, 1, 2, 3, 4]])
    with pytest.raises(RecordingError, match=r"noacc\.csv: no accelerometer columns found \(looked for acc_x"
                                             r".*found: t, gx, gy, gz, x\)"):
        read_recording(p)
    p = write_text(tmp_path / "halfmag.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my"],
                   [[0, 1, 2, 3, 4, 5, 6, 7, 8]])
    with pytest.raises(RecordingError, match=r"halfmag\.csv: incomplete magnetometer: found mx, my but nothing "
                                             r"for mag_z"):
        read_recording(p)
    p = write_text(tmp_path / "twice.csv", ["t", "gx", "gyr_x", "gy", "gz", "ax", "ay", "az"],
                   [[0, 1, 1, 2, 3, 4, 5, 6]])
    with pytest.raises(RecordingError, match=r"'gx' and 'gyr_x' both look like gyr_x; pass columns="):
        read_recording(p)


def _good_rows(n=20):
    t, gyr, acc, _, _ = imu(n)
    return [[f"{t[i]:.2f}", *(f"{v:.6f}" for v in gyr[i]), *(f"{v:.6f}" for v in acc[i])] for i in range(n)]


HEADER = ["time", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]


@pytest.mark.parametrize("chunked", [False, True])
def test_text_in_a_number_column_gives_line_and_column(tmp_path, chunked):
    rows = _good_rows()
    rows[15][2] = "abc"                     # line 17: header is line 1, rows start at line 2
    p = write_text(tmp_path / "data.csv", HEADER, rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:17:gyr_y: not a number: 'abc'")):
        if chunked:
            list(iter_recording(p, chunk_samples=4))
        else:
            read_recording(p)


def test_line_numbers_count_header_comment_and_blank_lines(tmp_path):
    rows = _good_rows(6)
    rows[4][5] = "1.2.3"
    text = "# logger v1\n\n" + ",".join(HEADER) + "\n" + "\n".join(",".join(r[:4] + [""] * 0 + r[4:]) for r in rows[:2])
    text += "\n\n" + "\n".join(",".join(r) for r in rows[2:]) + "\n"
    p = tmp_path / "lines.csv"
    p.write_text(text)
    # lines: 1 comment, 2 blank, 3 header, 4-5 rows 0-1, 6 blank, 7-10 rows 2-5 -> row 4 is line 9
    with pytest.raises(RecordingError, match=re.escape(f"{p}:9:acc_y: not a number: '1.2.3'")):
        read_recording(p)


def test_truncated_last_line(tmp_path):
    rows = _good_rows(10)
    p = tmp_path / "cut.csv"
    text = ",".join(HEADER) + "\n" + "\n".join(",".join(r) for r in rows) + "\n" + ",".join(rows[0][:3])
    p.write_text(text)                      # line 12 has 3 of 7 fields, no final newline
    with pytest.raises(RecordingError, match=re.escape(f"{p}:12: truncated last line (3 of 7 fields)")):
        read_recording(p)
    with pytest.raises(RecordingError, match="truncated last line"):
        iter_recording(p, chunk_samples=3)   # checked when the reader is made
    p.write_text(text + "\n\n")              # trailing blank lines do not hide it
    with pytest.raises(RecordingError, match=re.escape(f"{p}:12: truncated last line (3 of 7 fields)")):
        read_recording(p)


def test_too_many_fields(tmp_path):
    rows = _good_rows(10)
    rows[6].append("7")
    p = write_text(tmp_path / "wide.csv", HEADER, rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:8: too many fields (8; the header has 7)")):
        read_recording(p)


@pytest.mark.parametrize("chunk", [None, 1, 3])
def test_non_increasing_time(tmp_path, chunk):
    rows = _good_rows(8)
    rows[3][0] = "0.04"                     # line 5: 0.04 after 0.02 is fine; line 6: 0.04 after 0.04 is not
    rows[2][0] = "0.02"
    rows[4][0] = "0.03"
    p = write_text(tmp_path / "data.csv", HEADER, rows)
    msg = re.escape(f"{p}:6:time: time does not increase (0.03 after 0.04)")
    with pytest.raises(RecordingError, match=msg):
        read_recording(p) if chunk is None else list(iter_recording(p, chunk_samples=chunk))
    rows[4][0] = "0.04"
    p = write_text(tmp_path / "data.csv", HEADER, rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:6:time: time does not increase (0.04 after 0.04)")):
        read_recording(p)


def test_missing_time_value(tmp_path):
    rows = _good_rows(8)
    rows[5][0] = ""
    p = write_text(tmp_path / "data.csv", HEADER, rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:7:time: time is missing or not finite")):
        read_recording(p)
    rows[5][0] = "NaN"
    p = write_text(tmp_path / "data.csv", HEADER, rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:7:time: time is missing or not finite")):
        read_recording(p)


def test_empty_and_header_only_files(tmp_path):
    p = tmp_path / "data.csv"
    p.write_text("")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: empty file")):
        read_recording(p)
    p.write_text("\n\n  \n")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: empty file")):
        read_recording(p)
    p.write_text("// Update Rate: 100.0Hz\n// Firmware Version: 4.0.2\n")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: empty file (no column header")):
        read_recording(p)
    p.write_text(",".join(HEADER) + "\n\n")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: no data rows after the column header (line 1)")):
        read_recording(p)
    with pytest.raises(RecordingError, match="no data rows"):
        list(iter_recording(p, chunk_samples=2))


def test_a_new_format_is_one_module_and_one_registry_line(tmp_path, monkeypatch):
    """A format module (NAME, SUFFIXES, open_source) added to registry.FORMATS is read by
    read_recording, iter_recording and format="auto"."""
    import types

    from coahrs.io import registry
    from coahrs.io.columns import Layout

    class Source:                       # six whitespace-separated numbers a line: gyr, acc
        format = "sixcol"

        def __init__(self, path, opts):
            self.path, self.name, self.reference_frame, self.rate_hz = path, "six", "ENU", 10.0
            self.layout = Layout(roles={}, units={"gyr": ("rad/s", "file"), "acc": ("m/s2", "file")})
            self.data = np.loadtxt(path, ndmin=2)

        def chunks(self, chunk_samples):
            step = chunk_samples or len(self.data)
            for i in range(0, len(self.data), step):
                d = self.data[i:i + step]
                yield {"n": len(d), "start": i, "lines": None, "gyr": d[:, :3], "acc": d[:, 3:], "mag": None,
                       "reference": None, "mask": None, "time": None, "extra": {}}

        def no_data(self):
            return RecordingError(self.path, "no samples")

    six = types.ModuleType("sixcol")
    six.NAME, six.SUFFIXES, six.open_source = "sixcol", (".six",), Source
    monkeypatch.setattr(registry, "FORMATS", registry.FORMATS + (six,))               # the one line
    monkeypatch.setattr(registry, "FORMAT_NAMES", registry.FORMAT_NAMES + ("sixcol",))  # computed from it
    p = tmp_path / "a.six"
    data = np.column_stack([np.zeros((5, 3)), np.tile([0.0, 0.0, G], (5, 1))])
    np.savetxt(p, data)
    chunked = concat(list(iter_recording(p, chunk_samples=2)))
    for rec in (read_recording(p), read_recording(p, format="sixcol"), chunked):
        assert len(rec) == 5 and rec.rate_hz == 10.0 and rec.name == "six"
        np.testing.assert_array_equal(rec.acc, data[:, 3:])


def test_unknown_files(tmp_path):
    with pytest.raises(RecordingError, match=r"nothere\.csv: no such file"):
        read_recording(tmp_path / "nothere.csv")
    p = tmp_path / "x.bin"
    p.write_bytes(b"\x00\x01")
    with pytest.raises(RecordingError, match=r"x\.bin: unknown file type '\.bin' "
                                             r"\(formats: csv, xsens, xsens_dot, broad, [a-z_, ]*npz[a-z_, ]*\); pass format="):
        read_recording(p)
    with pytest.raises(ValueError, match="format must be one of"):
        read_recording(p, format="excel")
    for folder, format in ((tmp_path, "csv"), (tmp_path, "auto"), (tmp_path / "trial.csv", "auto")):
        folder.mkdir(exist_ok=True)
        with pytest.raises(RecordingError, match=re.escape(f"{folder}: is a folder, not a file")):
            read_recording(folder, format=format)
        with pytest.raises(RecordingError, match=re.escape(f"{folder}: is a folder, not a file")):
            iter_recording(folder, format=format)
    with pytest.raises(RecordingError, match=r"nothere\.bin: no such file"):
        read_recording(tmp_path / "nothere.bin")


def cli_spelling(keyword, example):
    """The CLI's options, as a caller of RecordingError.message would spell them."""
    if keyword == "columns":
        return f"--column {example}"
    return {"rate_hz": "--rate", "format": "--format"}.get(keyword, "--" + keyword.replace("_", "-")) + f" {example}"


def test_errors_and_warnings_name_the_fixing_option(tmp_path):
    p = write_text(tmp_path / "nt.csv", ["gx", "gy", "gz", "ax", "ay", "az"], [[0, 0, 0, 0, 0, G]] * 3)
    with pytest.raises(RecordingError) as info:
        read_recording(p)
    err = info.value
    assert err.option == ("rate_hz", "100")
    assert str(err).endswith("; pass rate_hz=100") and str(err).startswith(f"{p}: no time column")
    assert err.message(cli_spelling) == str(err)[: -len("rate_hz=100")] + "--rate 100"
    p = write_text(tmp_path / "two.csv", ["t", "gx", "gyr_x", "gy", "gz", "ax", "ay", "az"],
                   [[0.01 * i, 0, 0, 0, 0, 0, 0, G] for i in range(3)])
    with pytest.raises(RecordingError) as info:
        read_recording(p)
    assert info.value.option == ("columns", "gyr_x=NAME")
    assert str(info.value) == f"{p}: columns 'gx' and 'gyr_x' both look like gyr_x; pass columns={{'gyr_x': ...}}"
    assert info.value.message(cli_spelling) == (f"{p}: columns 'gx' and 'gyr_x' both look like gyr_x; "
                                                f"pass --column gyr_x=NAME")
    p = write_text(tmp_path / "nogyr.csv", ["t", "ax", "ay", "az"], [[0.01 * i, 0, 0, G] for i in range(3)])
    with pytest.raises(RecordingError, match=r"no gyroscope columns found .*; pass columns=\{'gyr_x': \.\.\.\}$"):
        read_recording(p)
    with pytest.raises(RecordingError) as info:
        read_recording(tmp_path / "x.xlsx")
    assert info.value.message(cli_spelling) == f"{tmp_path / 'x.xlsx'}: no such file"   # no fix, no option
    assert info.value.option is None
    t, gyr, acc, _, _ = imu(50)
    p = write_text(tmp_path / "g.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az"],
                   [[t[i], *gyr[i], *(acc[i] / G)] for i in range(50)])
    with pytest.warns(UnitWarning) as caught:
        read_recording(p, acc_unit="m/s2")       # an explicit option the data contradict: trusted, warned
    (w,) = [c.message for c in caught]
    assert w.option == ("acc_unit", "g") and str(w).endswith("; pass acc_unit='g'")
    assert w.message(cli_spelling) == str(w)[: -len("acc_unit='g'")] + "--acc-unit g"
    # the fix is part of the picklable state (errors cross process boundaries in batch and tune)
    import pickle

    again = pickle.loads(pickle.dumps(err))
    assert (str(again), again.option, again.path) == (str(err), err.option, err.path)
    again = pickle.loads(pickle.dumps(w))
    assert (str(again), again.option) == (str(w), w.option)
    with pytest.raises(ValueError, match="option must be a"):
        RecordingError(p, "bad", option="rate_hz")


def test_recording_error_is_a_value_error_and_pickles(tmp_path):
    e = RecordingError("data.csv", "not a number: 'abc'", line=17, column="gyr_y")
    assert isinstance(e, ValueError)
    assert str(e) == "data.csv:17:gyr_y: not a number: 'abc'"
    assert (e.path, e.line, e.column, e.problem) == ("data.csv", 17, "gyr_y", "not a number: 'abc'")
    back = pickle.loads(pickle.dumps(e))
    assert str(back) == str(e) and back.line == 17
    assert str(RecordingError("data.csv", "empty file")) == "data.csv: empty file"
    assert str(pickle.loads(pickle.dumps(RecordingError("whole message")))) == "whole message"


# ---------------------------------------------------------------------------------------------
# Xsens MT Manager exports
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sep", ["\t", ","], ids=["tab", "comma"])
def test_xsens_export(tmp_path, sep):
    p = tmp_path / "MT_012005D6-000-000_00B4A1B2.txt"
    d = xsens_export(p, sep=sep)
    rec = read_recording(p)
    np.testing.assert_allclose(rec.gyr, d["gyr"], atol=5e-7)
    np.testing.assert_allclose(rec.acc, d["acc"], atol=5e-7)
    np.testing.assert_allclose(rec.mag, d["mag"], atol=5e-7)
    np.testing.assert_allclose(rec.reference, d["q"], atol=5e-7)
    assert rec.reference_frame == "ENU"                       # the MTi default (no "Coordinate system" line)
    assert rec.rate_hz == 100.0                                # from "// Update Rate: 100.0Hz"
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "a.u."}
    # SampleTimeFine (100 µs ticks) wraps at 2^32 after 20 samples: unwrapped, 10 ms steps throughout
    assert d["ticks"][19] > d["ticks"][20]
    np.testing.assert_allclose(np.diff(rec.t_s), 0.01, atol=1e-9)
    assert rec.t_s[0] == pytest.approx((2**32 - 2000) * 1e-4)
    assert rec.gaps == []
    # PacketCounter (also wrapping) is kept as an extra column
    np.testing.assert_array_equal(rec.extra["PacketCounter"], d["packet"])
    assert list(rec.extra) == ["PacketCounter"]
    assert read_recording(p, format="xsens").rate_hz == 100.0


def test_xsens_export_with_windows_line_endings(tmp_path):
    p = tmp_path / "win.txt"
    d = xsens_export(p, n=12)
    p.write_bytes(p.read_bytes().replace(b"\n", b"\r\n"))
    rec = read_recording(p)
    np.testing.assert_allclose(rec.gyr, d["gyr"], atol=5e-7)
    assert rec.rate_hz == 100.0 and len(rec) == 12
    text = p.read_bytes()
    p.write_bytes(text[: text.rstrip().rfind(b"\t")])            # cut inside the last line
    with pytest.raises(RecordingError, match=re.escape(f"{p}:20: truncated last line (14 of 15 fields)")):
        read_recording(p)


def test_xsens_new_header_with_coordinate_system_and_no_update_rate(tmp_path):
    p = tmp_path / "export.csv"
    d = xsens_export(p, header=XSENS_HEADER_NEW, stf_step=25, n=30)      # 400 Hz
    rec = read_recording(p)
    assert rec.reference_frame == "NED"
    assert rec.rate_hz == pytest.approx(400.0)                 # 1 / median step of SampleTimeFine
    np.testing.assert_allclose(rec.reference, d["q"], atol=5e-7)


def test_xsens_packet_counter_only_and_gaps(tmp_path):
    p = tmp_path / "pc.txt"
    d = xsens_export(p, stf=False, drop=(40, 41, 42), quat_names=("Quat_w", "Quat_x", "Quat_y", "Quat_z"))
    rec = read_recording(p)
    assert d["packet"][35] == 65535 and d["packet"][36] == 0  # wraps at 65536
    np.testing.assert_allclose(rec.reference, d["q"], atol=5e-7)
    # 16-bit counter unwrapped, divided by the update rate; dropped packets 40-42 are one gap
    assert len(rec) == 57 and rec.rate_hz == 100.0
    assert rec.t_s[0] == pytest.approx(65500 / 100.0)
    [(i, dt)] = rec.gaps
    assert i == 40 and dt == pytest.approx(0.04)
    dt_s = rec.dt_s()
    assert dt_s[40] == pytest.approx(0.04) and np.allclose(np.delete(dt_s, 40), 0.01)


def test_xsens_empty_sample_time_fine_falls_back_to_packet_counter(tmp_path):
    p = tmp_path / "nan.txt"
    _, gyr, acc, _, _ = imu(10)
    rows = [[str(100 + i), "NaN", *(f"{v:.6f}" for v in (*acc[i], *gyr[i]))] for i in range(10)]
    write_text(p, ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z"], rows,
               sep="\t", pre=XSENS_HEADER_OLD)
    rec = read_recording(p)
    np.testing.assert_allclose(rec.t_s, (100 + np.arange(10)) / 100.0)
    assert rec.mag is None and rec.reference is None


def test_xsens_euler_angles_become_the_reference(tmp_path):
    p = tmp_path / "euler.txt"
    _, gyr, acc, _, q = imu(10)
    rpy = euler_from_quat(q)
    rows = [[str(i), str(1000 + 100 * i), *(f"{v:.9f}" for v in (*acc[i], *gyr[i], *rpy[i]))] for i in range(10)]
    write_text(p, ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z",
                   "Roll", "Pitch", "Yaw"], rows, sep="\t", pre=XSENS_HEADER_OLD)
    rec = read_recording(p)
    np.testing.assert_allclose(rec.reference, quat_from_euler(rpy), atol=1e-9)
    assert rec.extra.keys() == {"PacketCounter"}


def test_xsens_bad_counters(tmp_path):
    p = tmp_path / "back.txt"
    xsens_export(p, n=10, stf0=5000)
    text = p.read_text().splitlines()
    fields = text[7 + 4].split("\t")       # header block: 7 lines, columns line 8, sample 3 on line 12
    fields[1] = "5100"                     # sample 3 goes back to the tick of sample 1
    text[7 + 4] = "\t".join(fields)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(RecordingError, match=re.escape(f"{p}:12:SampleTimeFine: time does not increase "
                                                       f"(5100 after 5200)")):
        read_recording(p)
    p2 = tmp_path / "norate.txt"
    xsens_export(p2, n=10, stf=False, header=XSENS_HEADER_NEW)
    with pytest.raises(RecordingError, match=r"norate\.txt: time from PacketCounter needs the update rate"):
        read_recording(p2)
    assert read_recording(p2, rate_hz=100).rate_hz == 100.0


# ---------------------------------------------------------------------------------------------
# BROAD HDF5
# ---------------------------------------------------------------------------------------------


def test_broad_reader(tmp_path):
    p = broad_file(tmp_path / "07_trial.hdf5")
    rec = read_broad(p)
    assert len(rec) == 50 and rec.rate_hz == 285.7 and rec.reference_frame == "ENU"
    assert rec.mask.dtype == bool and rec.mask.sum() == 17
    assert rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    assert sorted(rec.extra) == ["opt_pos_x", "opt_pos_y", "opt_pos_z"]
    assert rec.t_s is None and rec.name == "07_trial"
    assert_same(rec, read_recording(p))


def test_broad_bad_files(tmp_path):
    p = tmp_path / "fake.hdf5"
    p.write_text("not hdf5 at all")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a readable HDF5 file")):
        read_broad(p)
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a readable HDF5 file")):
        read_recording(p)
    p = broad_file(tmp_path / "part.h5", missing=("imu_mag", "sampling_rate"))
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a BROAD trial, missing imu_mag, attribute "
                                                       f"sampling_rate")):
        read_recording(p)
    with pytest.raises(ValueError):          # still a ValueError for callers of the old read_broad
        read_broad(p)


# ---------------------------------------------------------------------------------------------
# Unit warnings, gaps
# ---------------------------------------------------------------------------------------------


def test_units_are_checked_against_the_data(tmp_path):
    # Units by physics (coahrs.io.units): an undeclared unit is inferred, a declared one the data
    # contradict is refused, an explicit option the data contradict is trusted with a warning.
    t, gyr, acc, _, _ = imu(50)
    in_g = write_text(tmp_path / "g.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az"],
                      [[t[i], *gyr[i], *(acc[i] / G)] for i in range(50)])
    rec = read_recording(in_g)                    # no warning (the fixture turns warnings into errors)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    assert (rec.unit_evidence["acc"]["file_unit"], rec.unit_evidence["acc"]["source"]) == ("g", "inferred")
    assert rec.unit_evidence["acc"]["evidence"].startswith("the accelerometer norm at rest (1 windows of 50 samples) "
                                                           "is 1.00")
    read_recording(in_g, acc_unit="g")
    with pytest.warns(UnitWarning, match=re.escape(f"{in_g}: the accelerometer is in m/s2 (option), but the data say "
                                                   "g: the accelerometer norm") + r".*; pass acc_unit='g'$"):
        read_recording(in_g, acc_unit="m/s2")
    in_ms2 = write_text(tmp_path / "ms2.csv", ["t", "gx", "gy", "gz", "ax_g", "ay_g", "az_g"],
                        [[t[i], *gyr[i], *acc[i]] for i in range(50)])
    with pytest.raises(RecordingError, match=r"ms2\.csv: the accelerometer is in g \(column name\), but the data say "
                                             r"m/s2: .*; pass acc_unit='m/s2'$"):
        read_recording(in_ms2)
    with pytest.warns(UnitWarning, match=r"is in g \(option\), but the data say m/s2"):
        read_recording(tmp_path / "ms2.csv", acc_unit="g")
    t, gyr, acc = unphysical_imu(50)
    in_deg = write_text(tmp_path / "deg.csv", ["t", "gx", "gy", "gz", "ax", "ay", "az"],
                        [[t[i], *np.degrees(gyr[i] * 20), *acc[i]] for i in range(50)])
    # no turning of gravity to tell deg/s from mrad/s, and too fast for rad/s: refused
    with pytest.raises(RecordingError, match=re.escape(f"{in_deg}: cannot tell the gyroscope's unit (deg/s or mrad/s; "
                                                       "not rad/s)") + r".*over 50 rad/s.*; pass gyr_unit='deg/s'$"):
        read_recording(in_deg)
    read_recording(in_deg, gyr_unit="deg/s")
    with pytest.raises(RecordingError, match="cannot tell the gyroscope's unit"):
        list(iter_recording(in_deg, chunk_samples=7))


def test_gaps_are_reported_not_smoothed(tmp_path):
    t = np.r_[np.arange(10), np.arange(13, 20), 21, 22] * 0.01   # one 30-ms gap at 10, one 20-ms gap at 17
    rows = [[f"{v:.2f}", 0.1, 0.0, 0.0, 0.0, 0.0, G] for v in t]
    p = write_text(tmp_path / "gaps.csv", HEADER, rows)
    sensors = {"gyr_unit": "rad/s", "acc_unit": "m/s2"}    # a constant rate with gravity still: no unit fits
    rec = read_recording(p, **sensors)
    assert rec.rate_hz == pytest.approx(100.0)
    assert [i for i, _ in rec.gaps] == [10, 17]
    assert [round(dt, 6) for _, dt in rec.gaps] == [0.04, 0.02]
    np.testing.assert_allclose(rec.t_s, t, rtol=1e-12)              # kept as in the file
    dt = rec.dt_s()
    assert dt.shape == (len(t),) and dt[0] == dt[1]
    assert dt[10] == pytest.approx(0.04) and dt[17] == pytest.approx(0.02)
    part = rec.slice(5, 15)
    assert part.gaps == [(5, rec.gaps[0][1])] and len(part) == 10
    np.testing.assert_array_equal(part.t_s, rec.t_s[5:15])
    assert rec.slice(10, 17).gaps == []                              # the step into sample 10 is outside
    # a gap across a chunk boundary is index 0 of the chunk after it
    chunks = list(iter_recording(p, chunk_samples=10, **sensors))
    assert chunks[1].gaps[0][0] == 0
    assert concat(chunks).gaps == rec.gaps


def test_rate_from_the_first_steps_is_the_same_for_all_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(assembly, "RATE_STEPS", 10)
    t = np.r_[np.arange(11) * 0.01, 0.1 + np.arange(1, 40) * 0.02]  # 100 Hz, then 50 Hz
    rows = [[f"{v:.2f}", 0.1, 0.0, 0.0, 0.0, 0.0, G] for v in t]
    p = write_text(tmp_path / "rate.csv", HEADER, rows)
    sensors = {"gyr_unit": "rad/s", "acc_unit": "m/s2"}    # a constant rate with gravity still: no unit fits
    rec = read_recording(p, **sensors)
    assert rec.rate_hz == pytest.approx(100.0)
    assert len(rec.gaps) == 39                                       # every 20-ms step is a gap at 100 Hz
    for chunk in (1, 3, 10, 11, 1000):
        chunks = list(iter_recording(p, chunk_samples=chunk, **sensors))
        assert {c.rate_hz for c in chunks} == {rec.rate_hz}
        assert_same(concat(chunks), rec)


# ---------------------------------------------------------------------------------------------
# Chunked reading equals one read
# ---------------------------------------------------------------------------------------------


def _csv_with_everything(path):
    t, gyr, acc, mag, q = imu(45)
    t = np.delete(t, [20, 21])
    rows = [[t[i], *gyr[i], *acc[i], *mag[i], *q[i], i % 2, 3 * i] for i in range(len(t))]
    header = ["time", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
              "quat_w", "quat_x", "quat_y", "quat_z", "mask", "counter"]
    write_text(path, header, rows)
    text = path.read_text().splitlines()
    text.insert(10, "")                       # blank lines inside are skipped
    text.insert(30, "")
    path.write_text("\n".join(text) + "\n\n")


def _make(kind, tmp_path):
    if kind == "csv":
        p = tmp_path / "all.csv"
        _csv_with_everything(p)
        return p
    if kind == "xsens":
        p = tmp_path / "xsens.txt"
        xsens_export(p, drop=(5, 30))
        return p
    if kind == "broad":
        return broad_file(tmp_path / "b.hdf5")
    rec = read_recording(_make("csv", tmp_path))
    p = tmp_path / f"rec.{kind}"
    write_recording(p, rec)
    return p


@pytest.mark.parametrize("kind", ["csv", "xsens", "broad", "parquet", "npz"])
@pytest.mark.parametrize("chunk", [1, 2, 7, 16, 10**6])
def test_chunked_reading_equals_one_read(tmp_path, kind, chunk):
    p = _make(kind, tmp_path)
    whole = read_recording(p)
    chunks = list(iter_recording(p, chunk_samples=chunk))
    assert all(0 < len(c) <= chunk for c in chunks)
    assert len(chunks) == -(-len(whole) // chunk) or kind == "csv"
    assert_same(concat(chunks), whole)
    if whole.t_s is not None:
        for c in chunks:
            assert c.t_s.shape == (len(c),)


def test_chunk_samples_is_checked(tmp_path):
    p = _make("csv", tmp_path)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="chunk_samples must be a positive integer"):
            iter_recording(p, chunk_samples=bad)


# ---------------------------------------------------------------------------------------------
# Recordings: write_recording round trips
# ---------------------------------------------------------------------------------------------


names = st.text(alphabet="abcxyz_0123456789", min_size=1, max_size=8)


@st.composite
def recordings(draw):
    n = draw(st.integers(1, 25))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    rate = draw(st.floats(1.0, 2000.0))
    gyr = rng.uniform(-20, 20, size=(n, 3))
    acc = rng.uniform(3, 15, size=(n, 3)) * rng.choice([-1, 1], size=(n, 3))
    mag = rng.normal(size=(n, 3)) * 40 if draw(st.booleans()) else None
    ref = None
    if draw(st.booleans()):
        ref = rng.normal(size=(n, 4))
        ref[rng.random(n) < 0.3] = np.nan
    mask = rng.random(n) < 0.5 if draw(st.booleans()) else None
    t = None
    if draw(st.booleans()):
        # jittered steps around 1 / rate with a few gaps: the rate the file states matches its stamps
        gap = (np.arange(n) % 10 == 5) & (rng.random(n) < 0.5)
        steps = rng.uniform(0.95, 1.05, size=n) * np.where(gap, rng.uniform(1.5, 3.0, size=n), 1.0)
        t = draw(st.floats(-1e3, 1e3)) + np.cumsum(steps / rate)
    extra = {}
    for key in draw(st.lists(names, max_size=3, unique=True)):
        kind = draw(st.sampled_from(["f", "i", "b"]))
        extra[key] = {"f": rng.normal(size=n), "i": rng.integers(-5, 5, size=n),
                      "b": rng.random(n) < 0.5}[kind]
    if extra and draw(st.booleans()):
        extra["gyr_x"] = rng.normal(size=n)             # an extra named like a role column
    units = {"gyr": "rad/s", "acc": "m/s2"}
    if mag is not None:
        units["mag"] = draw(st.sampled_from(["uT", "a.u.", "unknown"]))
    return Recording(gyr=gyr, acc=acc, mag=mag, rate_hz=rate, reference=ref,
                     reference_frame=draw(st.sampled_from(["ENU", "NED", "NWU"])), mask=mask,
                     name=draw(names), extra=extra, t_s=t, units=units)


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
@examples(40, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rec=recordings())
def test_write_recording_round_trip(suffix, rec):
    with tempfile.TemporaryDirectory() as tmp:
        p = os.path.join(tmp, "rec" + suffix)
        write_recording(p, rec)
        back = read_recording(p)
        assert back.source == p
        assert_same(back, rec, source=False)
        assert os.listdir(tmp) == ["rec" + suffix]
        assert_same(concat(iter_recording(p, chunk_samples=4)), back)


def test_write_recording_of_what_was_read_round_trips(tmp_path):
    rec = read_recording(_make("xsens", tmp_path))
    assert rec.gaps
    for suffix in (".npz", ".parquet"):
        p = tmp_path / f"copy{suffix}"
        write_recording(p, rec)
        back = read_recording(p)
        assert_same(back, rec, source=False)


def test_parquet_from_elsewhere_uses_the_column_detection(tmp_path):
    t, gyr, acc, _, _ = imu(40)
    df = pd.DataFrame({"timestamp_ms": t * 1e3, "GyrX": gyr[:, 0], "GyrY": gyr[:, 1], "GyrZ": gyr[:, 2],
                       "ax_g": acc[:, 0] / G, "ay_g": acc[:, 1] / G, "az_g": acc[:, 2] / G,
                       "label": ["a"] * 40, "n": np.arange(40)})
    p = tmp_path / "other.parquet"
    df.to_parquet(p)
    rec = read_recording(p)
    np.testing.assert_allclose(rec.gyr, gyr)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    np.testing.assert_allclose(rec.t_s, t, rtol=1e-12)
    assert list(rec.extra) == ["n"] and rec.extra["n"].dtype == np.int64
    assert_same(concat(iter_recording(p, chunk_samples=3)), rec)
    bad = df.assign(GyrY=["x"] * 40)
    bad.to_parquet(p)
    with pytest.raises(RecordingError, match=re.escape(f"{p}::GyrY: not a number column") + "|"
                       + re.escape(f"{p}:GyrY: not a number column")):
        read_recording(p)
    p.write_text("not parquet")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a readable Parquet file")):
        read_recording(p)


def test_non_increasing_time_in_a_binary_file_names_the_sample(tmp_path):
    rec = read_recording(_make("csv", tmp_path))
    p = tmp_path / "r.parquet"
    write_recording(p, rec)
    table = pq.read_table(p)
    t = table.column("time_s").to_numpy().copy()
    t[5] = t[4]
    pq.write_table(table.set_column(0, "time_s", [t]), p)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:time_s: time does not increase (")
                       + r".* at sample 6"):
        read_recording(p)


def test_write_recording_rejects_bad_recordings(tmp_path):
    _, gyr, acc, _, _ = imu(5)
    with pytest.raises(ValueError, match="writes .npz or .parquet"):
        write_recording(tmp_path / "r.csv", Recording(gyr, acc, None, 100.0))
    with pytest.raises(ValueError, match=r"rec.acc must have shape \(5, 3\)"):
        write_recording(tmp_path / "r.npz", Recording(gyr, acc[:4], None, 100.0))
    with pytest.raises(ValueError, match="t_s must increase strictly"):
        write_recording(tmp_path / "r.npz", Recording(gyr, acc, None, 100.0, t_s=np.array([0, 1, 1, 2, 3.0])))
    with pytest.raises(ValueError, match="must be 1-D"):
        write_recording(tmp_path / "r.parquet", Recording(gyr, acc, None, 100.0, extra={"p": np.ones((5, 3))}))
    assert list(tmp_path.iterdir()) == []


def test_npz_bad_files(tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(b"garbage")
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a readable .npz file")):
        read_recording(p)
    np.savez(p, gyr=np.zeros((3, 3)))
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not a coahrs recording, missing acc, rate_hz")):
        read_npz(p)


def test_legacy_npz_and_shipped_example(tmp_path):
    rec = example_recording()
    assert len(rec) == 17142 and rec.rate_hz == pytest.approx(285.714, rel=1e-5)
    assert rec.units["mag"] == "uT" and rec.t_s is None and rec.mask is not None
    p = tmp_path / "legacy.npz"
    np.savez_compressed(p, gyr=rec.gyr[:10], acc=rec.acc[:10], rate_hz=np.float64(rec.rate_hz),
                        reference_frame=np.str_("ENU"), name=np.str_("old"), mag=rec.mag[:10])
    old = read_npz(p)
    np.testing.assert_array_equal(old.gyr, rec.gyr[:10])
    assert old.name == "old" and old.reference is None and old.units["mag"] == "unknown"
    write_npz(tmp_path / "new.npz", old)
    assert_same(read_npz(tmp_path / "new.npz"), old, source=False)


# ---------------------------------------------------------------------------------------------
# Recording methods
# ---------------------------------------------------------------------------------------------


def test_recording_methods():
    t, gyr, acc, mag, q = imu(10)
    t = t.copy()
    t[6:] += 0.05
    rec = Recording(gyr, acc, mag, 100.0, reference=q, mask=np.ones(10, bool), t_s=t,
                    extra={"k": np.arange(10), "scalar": np.float64(3.0)})
    assert len(rec) == 10
    assert rec.gaps == [(6, pytest.approx(0.06))]
    assert rec.duration_s == pytest.approx(t[-1] - t[0] + 0.01)
    assert rec.units["mag"] == "unknown"
    part = rec.slice(2, -2)
    assert len(part) == 6 and part.gaps == [(4, rec.gaps[0][1])]
    np.testing.assert_array_equal(part.extra["k"], np.arange(2, 8))
    assert part.extra["scalar"] == 3.0
    for key in ("gyr", "acc", "mag", "reference", "mask", "t_s"):
        np.testing.assert_array_equal(getattr(part, key), getattr(rec, key)[2:8])
    assert len(rec.slice(8, 3)) == 0 and len(rec.slice()) == 10
    single = rec.slice(4, 5)
    np.testing.assert_array_equal(single.dt_s(), [0.01])
    no_t = Recording(gyr, acc, None, 50.0)
    assert no_t.dt_s() is None and no_t.duration_s == pytest.approx(0.2) and no_t.gaps == []


# ---------------------------------------------------------------------------------------------
# Orientation files
# ---------------------------------------------------------------------------------------------


def _orient(n=25, seed=5):
    _, _, _, _, q = imu(n, seed=seed)
    q[3] = np.nan                              # a missing estimate
    err = {"err_total_deg": np.linspace(0, 5, n), "err_heading_deg": np.linspace(0, 3, n),
           "err_inclination_deg": np.linspace(0, 4, n)}
    return q, err


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".h5", ".hdf5"])
def test_orientation_round_trip(tmp_path, suffix):
    q, err = _orient()
    t = 0.5 + np.arange(len(q)) / 200.0
    p = tmp_path / f"est{suffix}"
    write_orientation(p, quat=q, frame="ned", t_s=t, rate_hz=200.0, errors=err)
    d = read_orientation(p)
    assert d["frame"] == "NED" and d["rate_hz"] == 200.0
    np.testing.assert_array_equal(d["time_s"], t)
    np.testing.assert_array_equal(d["quat"], q)
    ok = np.arange(len(q)) != 3
    np.testing.assert_array_equal(d["euler_deg"][ok], euler_from_quat(q[ok]))
    assert np.all(np.isnan(d["euler_deg"][3]))
    for k, v in err.items():
        np.testing.assert_array_equal(d[k], v)
    assert set(d) == {"time_s", "quat", "euler_deg", "frame", "rate_hz", *err}
    assert sorted(os.listdir(tmp_path)) == sorted([p.name] + ([p.name + ".json"] if suffix == ".csv" else []))


def test_orientation_file_layouts(tmp_path):
    q, err = _orient(6)
    write_orientation(tmp_path / "o.csv", quat=q, frame="ENU", rate_hz=100.0)
    lines = (tmp_path / "o.csv").read_text().splitlines()
    assert lines[0] == ",".join(ORIENTATION_COLUMNS)            # the header row first, no comment line
    assert len(lines) == 7
    table = np.loadtxt(tmp_path / "o.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 0], np.arange(6) / 100.0)
    side = json.loads((tmp_path / "o.csv.json").read_text())
    assert side == {"format": "coahrs orientation", "version": 1, "file": "o.csv", "frame": "ENU",
                    "rate_hz": 100.0, "columns": list(ORIENTATION_COLUMNS), "rows": 6,
                    "sha256": hashlib.sha256((tmp_path / "o.csv").read_bytes()).hexdigest()}
    write_orientation(tmp_path / "o.h5", quat=q, frame="ENU", t_s=np.arange(6.0), errors=err)
    with h5py.File(tmp_path / "o.h5") as f:
        assert set(f) == set(ORIENTATION_COLUMNS) | set(err)
        assert f.attrs["frame"] == "ENU" and "rate_hz" not in f.attrs
    assert read_orientation(tmp_path / "o.h5")["rate_hz"] is None
    write_orientation(tmp_path / "o.parquet", quat=q, frame="NWU", rate_hz=10.0)
    assert pq.read_schema(tmp_path / "o.parquet").names == list(ORIENTATION_COLUMNS)
    write_orientation(tmp_path / "o.dat", quat=q, frame="NWU", rate_hz=10.0, format="parquet")
    assert pq.read_table(tmp_path / "o.dat").num_rows == 6


def test_orientation_writer_in_chunks_equals_one_write(tmp_path):
    q, err = _orient(40)
    for suffix in (".csv", ".parquet", ".h5"):
        one, many = tmp_path / f"one{suffix}", tmp_path / f"many{suffix}"
        write_orientation(one, quat=q, frame="ENU", rate_hz=50.0, errors=err)
        with OrientationWriter(many, frame="ENU", rate_hz=50.0, error_columns=tuple(err)) as w:
            for i in range(0, 40, 7):       # times continue across writes
                w.write(q[i:i + 7], errors={k: v[i:i + 7] for k, v in err.items()})
            assert not many.exists()         # nothing at the target until the end
        a, b = read_orientation(one), read_orientation(many)
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], np.ndarray):
                np.testing.assert_array_equal(a[k], b[k])
            else:
                assert a[k] == b[k]
        np.testing.assert_allclose(a["time_s"], np.arange(40) / 50.0)


def test_orientation_writer_checks_its_input(tmp_path):
    q, err = _orient(5)
    with pytest.raises(ValueError, match="frame must be one of"):
        OrientationWriter(tmp_path / "o.csv", frame="XYZ")
    with pytest.raises(ValueError, match="cannot tell the format"):
        OrientationWriter(tmp_path / "o.xlsx", frame="ENU")
    with pytest.raises(ValueError, match="give t_s or rate_hz"):
        write_orientation(tmp_path / "o.csv", quat=q, frame="ENU")
    with pytest.raises(ValueError, match="errors must have exactly the keys"):
        with OrientationWriter(tmp_path / "o.csv", frame="ENU", rate_hz=1.0, error_columns=("err_total_deg",)) as w:
            w.write(q)
    with pytest.raises(ValueError, match=r"quat must have shape \(n, 4\)"):
        with OrientationWriter(tmp_path / "o.csv", frame="ENU", rate_hz=1.0) as w:
            w.write(q[:, :3])
    with pytest.raises(RuntimeError, match="with block"):
        OrientationWriter(tmp_path / "o.csv", frame="ENU", rate_hz=1.0).write(q)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".h5"])
def test_a_failed_write_leaves_no_file(tmp_path, monkeypatch, suffix):
    q, err = _orient(30)
    target = tmp_path / f"out{suffix}"
    backend = orientation_writer.BACKENDS[{".csv": "csv", ".parquet": "parquet", ".h5": "hdf5"}[suffix]]
    calls = []
    real = backend.append

    def failing(self, cols):
        calls.append(len(cols["time_s"]))
        if len(calls) == 2:
            raise OSError("disk full")
        real(self, cols)

    monkeypatch.setattr(backend, "append", failing)
    monkeypatch.setattr(orientation_writer, "WRITE_CHUNK", 10)
    with pytest.raises(OSError, match="disk full"):
        write_orientation(target, quat=q, frame="ENU", rate_hz=100.0, errors=err)
    assert calls == [10, 10]                 # it failed midway, after writing a first chunk
    assert list(tmp_path.iterdir()) == []
    # an existing file is left as it was
    target.write_text("old")
    calls.clear()
    with pytest.raises(OSError, match="disk full"):
        write_orientation(target, quat=q, frame="ENU", rate_hz=100.0)
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]
    # and an exception inside the with block of the writer removes its temporary file too
    with pytest.raises(KeyError):
        with OrientationWriter(target, frame="ENU", rate_hz=100.0):
            assert len(list(tmp_path.iterdir())) == 2
            raise KeyError("boom")
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]
    monkeypatch.setattr(backend, "append", real)
    write_orientation(target, quat=q, frame="ENU", rate_hz=100.0)
    pair = [target, Path(f"{target}.json")] if suffix == ".csv" else [target]
    assert len(read_orientation(target)["quat"]) == 30 and sorted(tmp_path.iterdir()) == sorted(pair)


def test_csv_and_sidecar_are_written_as_a_pair(tmp_path, monkeypatch):
    q, _ = _orient(8)
    target = tmp_path / "out.csv"
    write_orientation(target, quat=q, frame="ENU", rate_hz=100.0)
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken(path, write):
        raise OSError("disk full")

    monkeypatch.setattr(orientation_writer, "atomic_write", broken)     # the sidecar cannot be written
    with pytest.raises(OSError, match="disk full"):
        write_orientation(target, quat=q[:5], frame="NED", rate_hz=50.0)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old  # the old pair, untouched
    monkeypatch.undo()
    # a crash between the two renames leaves a new sidecar beside the old CSV: reported, not misread
    write_orientation(tmp_path / "new.csv", quat=q[:5], frame="NED", rate_hz=50.0)
    os.replace(tmp_path / "new.csv.json", tmp_path / "out.csv.json")
    with pytest.raises(RecordingError, match=re.escape(f"{target}: its sidecar out.csv.json was written for "
                                                       f"another version of the file")):
        read_orientation(target)
    # a sidecar that is not one
    (tmp_path / "out.csv.json").write_text('{"format": "something else"}')
    with pytest.raises(RecordingError, match=re.escape(f"{target}.json: not a sidecar of a coahrs orientation file")):
        read_orientation(target)
    (tmp_path / "out.csv.json").write_text('{"format": "coahrs orientation", "frame": "XYZ"}')
    with pytest.raises(RecordingError, match=re.escape(f"{target}.json: the frame must be one of")):
        read_orientation(target)
    # without its sidecar the CSV is still an orientation file, of unknown frame and rate
    (tmp_path / "out.csv.json").unlink()
    d = read_orientation(target)
    assert d["frame"] is None and d["rate_hz"] is None and len(d["quat"]) == 8


def test_old_csv_with_the_comment_line_is_still_read(tmp_path):
    p = tmp_path / "old.csv"
    p.write_text("# coahrs orientation; frame=NED; rate_hz=100.0\n" + ",".join(ORIENTATION_COLUMNS[:5])
                 + "\n0,1,0,0,0\n0.01,1,0,0,0\n")
    d = read_orientation(p)
    assert d["frame"] == "NED" and d["rate_hz"] == 100.0 and d["time_s"].tolist() == [0.0, 0.01]


@pytest.mark.parametrize("errors", [False, True])
@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".h5"])
def test_outputs_read_with_the_default_readers(tmp_path, suffix, errors):
    """Every output format read by a default reader gives exactly the documented columns: pandas'
    read_csv and read_parquet; for HDF5, h5py (pandas' read_hdf reads only PyTables layouts)."""
    q, err = _orient(12)
    err = err if errors else {}
    p = tmp_path / f"out{suffix}"
    write_orientation(p, quat=q, frame="ENU", rate_hz=100.0, errors=err)
    want = list(ORIENTATION_COLUMNS) + list(err)
    if suffix == ".h5":
        with h5py.File(p, "r") as f:
            assert sorted(f) == sorted(want) and json.loads(f.attrs["columns"]) == want
            table = {c: f[c][:] for c in want}
    else:
        df = pd.read_csv(p) if suffix == ".csv" else pd.read_parquet(p)
        assert list(df.columns) == want and len(df) == 12
        assert all(df[c].dtype == np.float64 for c in want)
        table = {c: df[c].to_numpy() for c in want}
    np.testing.assert_array_equal(table["time_s"], np.arange(12) / 100.0)
    np.testing.assert_array_equal(np.column_stack([table[c] for c in ("q_w", "q_x", "q_y", "q_z")]), q)
    for k, v in err.items():
        np.testing.assert_array_equal(table[k], v)


def test_a_failed_write_recording_leaves_no_file(tmp_path, monkeypatch):
    rec = read_recording(_make("csv", tmp_path))
    for p in tmp_path.iterdir():
        p.unlink()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    monkeypatch.setattr(pq, "write_table", broken)
    for suffix in (".npz", ".parquet"):
        with pytest.raises(OSError, match="disk full"):
            write_recording(tmp_path / f"r{suffix}", rec)
    assert list(tmp_path.iterdir()) == []


def test_read_orientation_bad_files(tmp_path):
    p = write_text(tmp_path / "rec.csv", HEADER, _good_rows(3))
    with pytest.raises(RecordingError, match=re.escape(f"{p}: not an orientation file: no column time_s, q_w")):
        read_orientation(p)
    q, _ = _orient(5)
    p = tmp_path / "o.csv"
    write_orientation(p, quat=q, frame="ENU", rate_hz=10.0)
    lines = p.read_text().splitlines()
    fields = lines[4].split(",")             # line 5 (the header row is line 1)
    fields[2] = "oops"                       # q_x
    lines[4] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    Path(f"{p}.json").unlink()               # an edited CSV no longer matches its sidecar
    with pytest.raises(RecordingError, match=re.escape(f"{p}:5:q_x: not a number: 'oops'")):
        read_orientation(p)
    with pytest.raises(RecordingError, match=r"no such file"):
        read_orientation(tmp_path / "none.csv")
    (tmp_path / "x.h5").write_text("nope")
    with pytest.raises(RecordingError, match=r"x\.h5: not a readable HDF5 file"):
        read_orientation(tmp_path / "x.h5")
    # an orientation CSV without the comment line (frame unknown)
    plain = tmp_path / "plain.csv"
    plain.write_text(",".join(ORIENTATION_COLUMNS[:5]) + "\n0,1,0,0,0\n0.1,1,0,0,0\n")
    d = read_orientation(plain)
    assert d["frame"] is None and d["euler_deg"].shape == (2, 3)
