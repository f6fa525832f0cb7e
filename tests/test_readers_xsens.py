"""Xsens exports as users have them (issue 14): Xsens DOT (Movella DOT app, DOT SDK) with and without
its header lines, told from MT Manager exports, which count time in other ticks and give the
gyroscope in other units.

The fixtures are written by the tests with made-up numbers in the exporters' layouts:

* the DOT app (2021) as in public recordings (``sep=,``, ``DeviceTag:,bei``, ``FirmwareVersion:,1.6.0``,
  ``AppVersion:,2021.0``, ``StartTime: ,2021-08-30_17:05:05_000 GMT+8``, a copyright line, a blank
  line, ``PacketCounter,SampleTimeFine,Euler_X,...,Acc_X,...,Gyr_X,...``; SampleTimeFine steps of
  8333 µs at 120 Hz, Gyr in deg/s of a sensor at rest, Acc in m/s²);
* the DOT Android SDK's logger (``XsensDotLogger``: the same lines with ``,,,,`` to the width of a
  row, ``SyncStatus:``, ``OutputRate:,60Hz``, ``FilterProfile:``, ``Measurement Mode:``, a
  ``Movella Technologies B. V.`` line, the column sets of its measurement modes);
* the Movella DOT app's information lines as users reported them (``DOT Identifier:``, ``Tag
  name:``, ``Firmware version:``, ``Filter profile:``);
* MT Manager exports: tab-separated, ``//`` header lines, ``Quat_q0..q3``, ``Roll, Pitch, Yaw``.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from coahrs import sim
from coahrs.frames import quat_from_euler
from coahrs.quaternion import quat_from_rotvec
from coahrs.io import RecordingError, UnitWarning, read_recording

from test_readers_layouts import read_both_ways  # whole and chunked, compared

D2R = math.pi / 180.0


def write(path, lines):
    path.write_bytes(("\n".join(lines) + "\n").encode("utf-8"))
    return path


def motion(n):
    """Gyr (deg/s), Acc (m/s²), Mag (a.u.) and a unit quaternion per sample, made up."""
    i = np.arange(n)[:, None]
    gyr = np.hstack([0.2 + 0.5 * i, -0.3 * i, 12.0 + 0 * i])
    acc = np.hstack([0.05 + 0 * i, 0.01 * i, -9.65 + 0 * i])
    mag = np.hstack([0.4 + 0 * i, -0.2 + 0.001 * i, 0.8 + 0 * i])
    half = 0.01 * i[:, 0]
    q = np.column_stack([np.cos(half), np.zeros(n), np.zeros(n), np.sin(half)])
    return gyr, acc, mag, q


def ticks(n, rate, start=2974023062):
    """SampleTimeFine of a DOT recording: µs, 32-bit."""
    return (start + np.round(np.arange(n) * 1e6 / rate).astype(np.int64)) % 2 ** 32


DOT_APP_2021 = ["sep=,", "DeviceTag:,bei", "FirmwareVersion:,1.6.0", "AppVersion:,2021.0",
                "StartTime: ,2021-08-30_17:05:05_000 GMT+8", "\u00a9 Xsens Technologies B. V. 2005-2021", ""]


def dot_sdk_preamble(width, rate="60Hz"):
    fill = "," * (width - 2)
    return (["sep=,"] + [f"{k},{v}{fill}" for k, v in (
        ("DeviceTag:", "Pelvis"), ("FirmwareVersion:", "2.4.0"), ("AppVersion:", "2023.6.0"),
        ("SyncStatus:", "Synced"), ("OutputRate:", rate), ("FilterProfile:", "General"),
        ("Measurement Mode:", "Custom Mode 5"), ("StartTime:", "2023-05-04 10:11:12.013 +0200"))]
        + [f"Movella Technologies B. V. 2005-2023,{fill}", ""])


DOT_APP_2023 = ["sep=,", "DOT Identifier:,D4:22:CD:00:03:7A", "Tag name:,Xsens DOT", "Firmware version:,2.6.0",
                "Filter profile:,General", ""]


def dot_rows(n, rate, cols, stf0=2974023062):
    gyr, acc, mag, q = motion(n)
    stf = ticks(n, rate, stf0)
    rpy = np.column_stack([np.zeros(n), np.zeros(n), np.degrees(2 * 0.01 * np.arange(n))])
    values = {"Quat": q, "Euler": rpy, "Acc": acc, "Gyr": gyr, "Mag": mag, "FreeAcc": acc + [0, 0, 9.81]}
    header = ["PacketCounter", "SampleTimeFine"]
    for c in cols:
        header += [f"{c}_{a}" for a in ("WXYZ" if c == "Quat" else "XYZ")]
    rows = []
    for i in range(n):
        row = [str(i), str(stf[i])]
        for c in cols:
            row += [f"{v:.14f}" for v in values[c][i]]
        rows.append(",".join(row))
    return header, rows, dict(gyr=gyr, acc=acc, mag=mag, q=q, rpy=rpy, stf=stf)


def check_dot(rec, d, rate, n):
    np.testing.assert_allclose(rec.gyr, d["gyr"] * D2R, rtol=1e-12)            # deg/s → rad/s
    np.testing.assert_allclose(rec.acc, d["acc"], rtol=1e-12)                   # m/s² as they are
    np.testing.assert_allclose(rec.t_s - rec.t_s[0], np.round(np.arange(n) * 1e6 / rate) * 1e-6, atol=1e-9)
    assert rec.rate_hz == pytest.approx(rate, rel=1e-4)
    assert rec.units["gyr"] == "rad/s" and rec.units["acc"] == "m/s2"
    assert rec.reference_frame == "ENU"


# ---------------------------------------------------------------------------------------------
# Xsens DOT with its header lines
# ---------------------------------------------------------------------------------------------


def test_dot_app_export_with_euler_angles(tmp_path):
    n = 40
    header, rows, d = dot_rows(n, 120.0, ["Euler", "Acc", "Gyr"])
    p = write(tmp_path / "bei_D4CA6EF17860_20210830_170505.csv", DOT_APP_2021 + [",".join(header)] + rows)
    rec = read_both_ways(p)
    check_dot(rec, d, 120.0, n)
    np.testing.assert_allclose(rec.reference, quat_from_euler(d["rpy"], degrees=True), atol=1e-12)
    assert rec.mag is None and list(rec.extra) == ["PacketCounter"]
    assert rec.t_s[0] == pytest.approx(2974.023062)                               # µs, not 100 µs ticks


def test_dot_sdk_export_rate_quaternion_and_magnetometer(tmp_path):
    n = 30
    header, rows, d = dot_rows(n, 60.0, ["Quat", "FreeAcc", "Acc", "Gyr", "Mag"])
    p = write(tmp_path / "Pelvis_20230504_101112_013.csv", dot_sdk_preamble(len(header)) + [",".join(header)] + rows)
    rec = read_both_ways(p)
    check_dot(rec, d, 60.0, n)
    assert rec.rate_hz == 60.0                                                    # from OutputRate:,60Hz
    np.testing.assert_allclose(rec.reference, d["q"], rtol=1e-12)
    np.testing.assert_allclose(rec.mag, d["mag"], rtol=1e-12)
    assert rec.units["mag"] == "a.u."
    assert set(rec.extra) == {"PacketCounter", "FreeAcc_X", "FreeAcc_Y", "FreeAcc_Z"}   # not the acceleration


def test_movella_dot_app_information_lines(tmp_path):
    n = 20
    header, rows, d = dot_rows(n, 30.0, ["Quat", "Acc", "Gyr", "Mag"])
    p = write(tmp_path / "dot.csv", DOT_APP_2023 + [",".join(header)] + rows)
    check_dot(read_both_ways(p), d, 30.0, n)


def test_dot_sample_time_fine_wraps_at_2_to_the_32_microseconds(tmp_path):
    n = 50
    header, rows, d = dot_rows(n, 120.0, ["Quat", "Acc", "Gyr"], stf0=2 ** 32 - 20 * 8333)
    assert d["stf"][25] < d["stf"][0]                                            # wrapped in the file
    p = write(tmp_path / "wrap.csv", DOT_APP_2021 + [",".join(header)] + rows)
    rec = read_both_ways(p)
    check_dot(rec, d, 120.0, n)
    assert rec.gaps == []


def test_dot_sensor_fusion_export_without_gyroscope_is_refused_with_why(tmp_path):
    # "Sensor fusion Mode - Extended(Quaternion)": orientation and free acceleration only
    header, rows, _ = dot_rows(20, 60.0, ["Quat", "FreeAcc"])
    pre = [ln.replace("Custom Mode 5", "Sensor fusion Mode - Extended(Quaternion)")
           for ln in dot_sdk_preamble(len(header))]
    p = write(tmp_path / "Pelvis_20210820_202113_836.csv", pre + [",".join(header)] + rows)
    with pytest.raises(RecordingError) as info:
        read_recording(p)
    msg = str(info.value)
    assert msg == (f"{p}:{len(pre) + 1}: an Xsens DOT export without Gyr_X, Gyr_Y, Gyr_Z or dq_W..dq_Z (measurement "
                   "mode 'Sensor fusion Mode - Extended(Quaternion)'): coahrs needs the angular velocity; record in a "
                   "measurement mode that outputs it (rate quantities, delta quantities, or a custom mode with angular "
                   "velocity)")
    # without the information lines, the DOT names still tell a DOT export: the same reason
    p = write(tmp_path / "cut.csv", [",".join(header)] + rows)
    with pytest.raises(RecordingError,
                       match=re.escape(f"{p}:1: an Xsens DOT export without Gyr_X, Gyr_Y, Gyr_Z or dq_W..dq_Z: ")):
        read_recording(p)


def test_dot_output_rate_that_is_no_rate(tmp_path):
    header, rows, _ = dot_rows(5, 60.0, ["Acc", "Gyr"])
    p = write(tmp_path / "bad.csv", dot_sdk_preamble(len(header), rate="fastHz") + [",".join(header)] + rows)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:6: the output rate in the header is not a positive "
                                                       f"number: 'fastHz'")):
        read_recording(p)


# ---------------------------------------------------------------------------------------------
# Without the header lines: told from MT Manager, or refused
# ---------------------------------------------------------------------------------------------


def test_dot_export_without_its_header_lines_is_not_read_as_mt_manager(tmp_path):
    # The users' report: a 120 Hz, 16 s DOT recording read as 1.2 Hz, 1627 s, Gyr taken as rad/s.
    n = 16 * 120
    header, rows, d = dot_rows(n, 120.0, ["Quat", "Acc", "Gyr", "Mag"])
    p = write(tmp_path / "no_preamble.csv", [",".join(header)] + rows)
    rec = read_recording(p)
    check_dot(rec, d, 120.0, n)
    assert rec.t_s[-1] - rec.t_s[0] == pytest.approx(16.0, abs=0.01)


def test_dot_euler_columns_tell_dot_without_a_step(tmp_path):
    # one row only: no SampleTimeFine step, but Euler_X..Z are DOT's names (MT Manager: Roll, Pitch, Yaw)
    header, rows, d = dot_rows(1, 60.0, ["Euler", "Acc", "Gyr"])
    p = write(tmp_path / "one.csv", [",".join(header)] + rows)
    rec = read_recording(p, rate_hz=60.0)
    np.testing.assert_allclose(rec.gyr, d["gyr"] * D2R, rtol=1e-12)


def test_mt_manager_export_without_its_header_lines_stays_mt_manager(tmp_path):
    n = 20
    gyr, acc, mag, q = motion(n)
    header = "\t".join(["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z"])
    rows = ["\t".join([str(i), str(5000 + 100 * i)] + [f"{v:.9f}" for v in (*acc[i], *gyr[i] * D2R)])
            for i in range(n)]
    p = write(tmp_path / "MT_0120_001.txt", [header] + rows)
    rec = read_both_ways(p)
    np.testing.assert_allclose(rec.gyr, gyr * D2R, atol=1e-9)                   # rad/s as they are
    assert rec.rate_hz == pytest.approx(100.0)                                   # 100 µs ticks
    np.testing.assert_allclose(np.diff(rec.t_s), 0.01, rtol=1e-9)


def test_xsens_export_that_cannot_be_told_is_refused(tmp_path):
    n = 10
    gyr, acc, _, _ = motion(n)
    header = ",".join(["PacketCounter", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z"])
    rows = [",".join([str(i)] + [f"{v:.9f}" for v in (*acc[i], *gyr[i])]) for i in range(n)]
    p = write(tmp_path / "counter_only.csv", [header] + rows)
    with pytest.raises(RecordingError, match=re.escape(
            f"{p}: cannot tell an Xsens DOT export (SampleTimeFine in µs, Gyr in deg/s) from an MT Manager one "
            f"(SampleTimeFine in 100 µs ticks, Gyr in rad/s) without its header lines: no column or SampleTimeFine "
            f"step tells them apart; pass format='xsens_dot'")):
        read_recording(p)
    rec = read_recording(p, format="xsens_dot", rate_hz=60.0)
    np.testing.assert_allclose(rec.gyr, gyr * D2R, rtol=1e-12)
    np.testing.assert_allclose(rec.t_s, np.arange(n) / 60.0)
    assert read_recording(p, format="xsens", rate_hz=60.0).gyr[1, 0] == pytest.approx(gyr[1, 0], rel=1e-8)


def test_xsens_export_whose_columns_and_step_disagree_is_refused(tmp_path):
    # MT Manager's quaternion names with DOT's µs steps
    header, rows, _ = dot_rows(6, 120.0, ["Quat", "Acc", "Gyr"])
    header = [h.replace("Quat_W", "Quat_q0").replace("Quat_X", "Quat_q1").replace("Quat_Y", "Quat_q2")
              .replace("Quat_Z", "Quat_q3") for h in header]
    p = write(tmp_path / "mixed.csv", [",".join(header)] + rows)
    with pytest.raises(RecordingError, match=re.escape(
            "without its header lines: the columns say MT Manager, the SampleTimeFine step of 8333 per sample says "
            "Xsens DOT; pass format='xsens_dot'")):
        read_recording(p)
    assert read_recording(p, format="xsens_dot").rate_hz == pytest.approx(120.0, rel=1e-4)



# ---------------------------------------------------------------------------------------------
# Xsens DOT delta quantities: dq (orientation increment) and dv (velocity increment) per sample
#
# The columns as the DOT SDK's Android logger writes them in its default (delta) mode
# ("PacketCounter,SampleTimeFine,dq_W,dq_X,dq_Y,dq_Z,dv[1],dv[2],dv[3],Mag_X,Mag_Y,Mag_Z,Quat_W,...,
# FreeAcc_X,...,Status"); some loggers spell the velocity increment dv_1, dv_2, dv_3.

def dot_delta_rows(rate, n_s=2.0, dv="dv[{}]", seed=3):
    """A noise-free simulated motion written as DOT delta quantities: dq = exp(½ ω Δt), dv = a Δt."""
    m = sim.make_recording("random", duration_s=n_s, rate_hz=rate, frame="ENU", seed=seed, sensor=None)
    n = len(m)
    dq = quat_from_rotvec(m.gyr / rate)
    dv_ = m.acc / rate
    stf = ticks(n, rate)
    header = (["PacketCounter", "SampleTimeFine", "dq_W", "dq_X", "dq_Y", "dq_Z"] + [dv.format(k) for k in (1, 2, 3)]
              + ["Mag_X", "Mag_Y", "Mag_Z", "Quat_W", "Quat_X", "Quat_Y", "Quat_Z", "Status"])
    rows = [",".join([str(i % 2 ** 16), str(stf[i])] + [f"{v:.15g}" for v in (*dq[i], *dv_[i], *m.mag[i], *m.quat[i])]
                     + ["0"]) for i in range(n)]
    return header, rows, m


def test_dot_delta_quantities_are_read_as_rates_with_the_stated_rate(tmp_path):
    header, rows, m = dot_delta_rows(60.0)
    p = write(tmp_path / "Pelvis_20230504_101112_013.csv", dot_sdk_preamble(len(header)) + [",".join(header)] + rows)
    rec = read_both_ways(p)
    # Δt = 1 / OutputRate: the simulated rates and specific forces come back to the digits written
    np.testing.assert_allclose(rec.gyr, m.gyr, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rec.acc, m.acc, rtol=1e-9, atol=1e-12)
    assert rec.rate_hz == 60.0 and rec.units["gyr"] == "rad/s" and rec.units["acc"] == "m/s2"
    assert rec.unit_evidence["gyr"]["source"] == "Xsens DOT dq over the sample period"
    np.testing.assert_allclose(rec.t_s - rec.t_s[0], np.round(np.arange(len(m)) * 1e6 / 60.0) * 1e-6, atol=1e-9)
    np.testing.assert_allclose(rec.reference, m.quat, atol=1e-12)
    # the increments are read as the rates, not kept again as extra columns
    assert not {"dq_W", "dq_X", "dv[1]"} & set(rec.extra) and "Status" in rec.extra
    # a rate option is the period too, and the stamps that contradict it are said
    with pytest.warns(UnitWarning, match=r"the time stamps step 0.01667 s \(60 Hz\), but the rate_hz option gives 50 Hz"):
        rec50 = read_recording(p, rate_hz=50.0)
    np.testing.assert_allclose(rec50.gyr, m.gyr * 50.0 / 60.0, rtol=1e-9, atol=1e-12)


def test_dot_delta_quantities_without_the_header_lines_take_the_period_from_sample_time_fine(tmp_path):
    header, rows, m = dot_delta_rows(60.0, dv="dv_{}")
    for lines in ([], DOT_APP_2021):             # removed by hand; the 2021 app's lines have no rate
        p = write(tmp_path / "dot.csv", lines + [",".join(header)] + rows)
        rec = read_recording(p)
        assert rec.format == "xsens_dot"
        # Δt is the median SampleTimeFine step, 16667 µs, against 1/60 s: 2e-5 apart
        np.testing.assert_allclose(rec.gyr, m.gyr, rtol=1e-4, atol=1e-9)
        np.testing.assert_allclose(rec.acc, m.acc, rtol=1e-4, atol=1e-9)
        assert rec.rate_hz == pytest.approx(60.0, rel=1e-4)


def test_dot_delta_quantities_next_to_rates_give_way_to_the_rates(tmp_path):
    header, rows, m = dot_delta_rows(60.0)
    gyr_deg = np.degrees(m.gyr) + 1.0               # a rate column that differs from dq: it must be the one read
    header = header + ["Gyr_X", "Gyr_Y", "Gyr_Z"]
    rows = [r + "," + ",".join(f"{v:.15g}" for v in g) for r, g in zip(rows, gyr_deg)]
    p = write(tmp_path / "dot.csv", dot_sdk_preamble(len(header)) + [",".join(header)] + rows)
    rec = read_recording(p)
    np.testing.assert_allclose(rec.gyr, np.radians(gyr_deg), rtol=1e-12)
    np.testing.assert_allclose(rec.acc, m.acc, rtol=1e-9, atol=1e-12)   # dv: no Acc columns
    assert "dq_X" in rec.extra


def test_dot_delta_quantities_errors(tmp_path):
    header, rows, _ = dot_delta_rows(60.0, n_s=0.5)
    pre = dot_sdk_preamble(len(header))
    fields = rows[7].split(",")
    fields[2:6] = ["2", "0", "0", "0"]                 # |dq| = 2: no rotation
    bad = rows[:7] + [",".join(fields)] + rows[8:]
    p = write(tmp_path / "bad.csv", pre + [",".join(header)] + bad)
    line = len(pre) + 1 + 8
    with pytest.raises(RecordingError) as err:
        read_recording(p)
    assert str(err.value).startswith(f"{p}:{line}:dq_W: dq is no orientation increment: |dq| = 2, not 1")
    p = write(tmp_path / "ok.csv", pre + [",".join(header)] + rows)
    with pytest.raises(ValueError, match=re.escape("gyr_unit='deg/s' does not apply: the file has no Gyr columns")):
        read_recording(p, gyr_unit="deg/s")
    # one row, no rate line: no period for the increments
    p = write(tmp_path / "one.csv", [",".join(header)] + rows[:1])
    with pytest.raises(RecordingError, match="delta quantities \\(dq, dv\\) need the sample period") as err:
        read_recording(p, format="xsens_dot")
    assert err.value.option[0] == "rate_hz"


# ---------------------------------------------------------------------------------------------
# MT Manager: MTw (Awinda) exports, one file per device
# ---------------------------------------------------------------------------------------------

# The header of an MTw export of MT Manager 2019 (one file per device, "MT_<station>_<trial>_<device>.txt"),
# as in OpenSim's OpenSense example data; and the columns of that export, with empty date and UTC
# columns, the orientation as a rotation matrix "Mat[i][j]" and an empty SampleTimeFine.
MTW_HEADER = ["// Start Time: Unknown", "// Update Rate: 100.0Hz", "// Filter Profile: human (46.1)",
              "// Option Flags: AHS Disabled ICC Disabled ", "// Firmware Version: 4.0.2"]
MTW_COLUMNS = (["PacketCounter", "SampleTimeFine", "Year", "Month", "Day", "Second", "UTC_Nano", "UTC_Year",
                "UTC_Month", "UTC_Day", "UTC_Hour", "UTC_Minute", "UTC_Second", "UTC_Valid",
                "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z", "Mag_X", "Mag_Y", "Mag_Z", "FreeAcc_E",
                "FreeAcc_N", "FreeAcc_U"] + [f"Mat[{i}][{j}]" for j in (1, 2, 3) for i in (1, 2, 3)])


def mtw_export(path, n, device="00B421E6", packet0=472):
    gyr, acc, mag, q = motion(n)
    lines = MTW_HEADER[:1] + [f"// Device ID: {device}"] + MTW_HEADER[1:] + ["\t".join(MTW_COLUMNS)]
    for i in range(n):
        row = [f"{packet0 + i:05d}"] + [""] * 13
        row += [f"{v:.6f}" for v in (*acc[i], *gyr[i] * D2R, *mag[i], *(acc[i] + [0, 0, 9.81]))]
        row += [f"{v:.6f}" for v in np.eye(3).T.ravel()]
        lines.append("\t".join(row))
    write(path, lines)
    return gyr * D2R, acc, mag


def test_mtw_exports_one_file_per_device(tmp_path):
    n = 25
    for k, device in enumerate(("00B421E6", "00B421ED")):
        p = tmp_path / f"MT_012005D6_009-001_{device}.txt"
        gyr, acc, mag = mtw_export(p, n, device, packet0=472 + k)
        rec = read_both_ways(p)
        assert rec.source == str(p) and rec.name == p.stem
        np.testing.assert_allclose(rec.gyr, gyr, atol=1e-6)                     # rad/s as they are
        np.testing.assert_allclose(rec.acc, acc, atol=1e-6)
        np.testing.assert_allclose(rec.mag, mag, atol=1e-6)
        assert rec.rate_hz == 100.0
        np.testing.assert_allclose(rec.t_s, (472 + k + np.arange(n)) / 100.0)   # from PacketCounter "00472"
        assert rec.reference is None and rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "a.u."}
        # free acceleration and the rotation matrix are kept, not taken for the accelerometer
        assert {"FreeAcc_E", "FreeAcc_N", "FreeAcc_U", "Mat[1][1]"} <= set(rec.extra)


def test_xsens_counters_that_are_no_ascii_digits_give_a_recording_error(tmp_path):
    # "²".isdigit() is True, int("²") a ValueError: the step is not told from such cells
    p = write(tmp_path / "u.csv", ["PacketCounter,SampleTimeFine,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z",
                                   "1,\u00b2,0,0,9.8,0,0,0", "2,\u00b3,0,0,9.8,0,0,0"])
    with pytest.raises(RecordingError, match="no column or SampleTimeFine step tells them apart"):
        read_recording(p)
