"""The text layouts of vendors' exports that the generic reader reads (issue 14).

Every fixture is written by its test in ``tmp_path`` from the vendor's documented layout (header
lines, column names, units, time format), with made-up numbers: Shimmer Consensys, EuRoC/ASL,
phyphox, CATS/biologging tags, data loggers with ``%`` comments, Excel's ``sep=`` hint.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, strategies as st
from profiles import examples

from coahrs.io import RecordingError, UnitWarning, iter_recording, read_recording
from coahrs.io.assembly import concat

N = 30


def write(path, lines, encoding="utf-8"):
    path.write_bytes(("\n".join(lines) + "\n").encode(encoding))
    return path


def read_both_ways(path, **kw):
    """read_recording, checked against iter_recording in chunks of 7 (every sensor array, the time
    stamps and the extra columns' names)."""
    rec = read_recording(path, **kw)
    parts = concat(list(iter_recording(path, chunk_samples=7, **kw)))
    for key in ("gyr", "acc", "mag", "t_s"):
        a, b = getattr(rec, key), getattr(parts, key)
        assert (a is None) == (b is None), key
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=key)
    assert sorted(rec.extra) == sorted(parts.extra)
    return rec


#: The made-up numbers of these fixtures are no motion (gravity does not turn as the gyroscope
#: says), so they cannot tell their units; a layout without unit names is read with its units given.
DECLARED = {"gyr_unit": "rad/s", "acc_unit": "m/s2"}


def gyr_acc(i):
    """Sample ``i``: gyro and specific force, made up, distinct per row."""
    return [0.01 * i, -0.02 * i, 0.5], [0.1, -0.2 + 0.001 * i, 9.8]


# ---------------------------------------------------------------------------------------------
# Lines around the header
# ---------------------------------------------------------------------------------------------


def _shimmer_lines(sep="\t", device="Shimmer_8A9D", names_row=False, format_row=False):
    """A Shimmer Consensys export: ``"sep=<tab>"``, the signal names ``<Device>_<Signal>_CAL`` and a
    row of units (``ms``, ``m/(s^2)``, ``deg/s``, ``local_flux*``), every line ending with the
    delimiter; optionally a row of formats (``CAL``) before the units, a row of device names
    above the signal names."""
    sig = (["Timestamp_Unix_CAL"] + [f"Accel_LN_{a}_CAL" for a in "XYZ"] + [f"Accel_WR_{a}_CAL" for a in "XYZ"]
           + [f"Gyro_{a}_CAL" for a in "XYZ"] + [f"Mag_{a}_CAL" for a in "XYZ"])
    names = [f"{device}_{s}" for s in sig]
    units = ["ms"] + ["m/(s^2)"] * 6 + ["deg/s"] * 3 + ["local_flux*"] * 3
    lines = [f'"sep={sep}"']
    if names_row:
        lines.append(sep.join([device] * len(names)) + sep)
    lines.append(sep.join(names) + sep)
    if format_row:
        lines.append(sep.join(["CAL"] * len(names)) + sep)
    lines.append(sep.join(units) + sep)
    for i in range(N):
        g, a = gyr_acc(i)
        wr = [x + 0.05 for x in a]
        row = [f"{1469636978000.0 + 10.0 * i:.3f}"] + [f"{x:.4f}" for x in a + wr + [57.3 * x for x in g]]
        lines.append(sep.join(row + ["0.3", "-0.2", "0.4"]) + sep)
    return lines


@pytest.mark.parametrize("names_row,format_row", [(False, False), (False, True), (True, True)])
def test_shimmer_consensys_export(tmp_path, names_row, format_row):
    p = write(tmp_path / "shimmer.csv", _shimmer_lines(names_row=names_row, format_row=format_row))
    rec = read_both_ways(p)
    assert len(rec) == N
    g, a = gyr_acc(3)
    np.testing.assert_allclose(rec.gyr[3], np.radians([57.3 * x for x in g]), rtol=1e-4)   # deg/s from the units row
    np.testing.assert_allclose(rec.acc[3], a, atol=1e-4)                   # the low-noise accelerometer
    np.testing.assert_allclose(rec.extra["Shimmer_8A9D_Accel_WR_X_CAL"], 0.15, atol=1e-4)
    assert rec.units["mag"] == "local_flux*"
    np.testing.assert_allclose(np.diff(rec.t_s), 0.010, atol=1e-6)           # Timestamp_Unix_CAL: ms
    assert rec.t_s[0] == pytest.approx(1469636978.0)


def test_shimmer_units_in_the_names_and_other_time_stamps(tmp_path):
    # "<name> (<unit>)" in one header row, a device label for prefix, all three time stamps
    names = ["ECG_Timestamp_CAL (ms)", "ECG_Timestamp_Unix_CAL (ms)", "ECG_TimestampSync_Unix_CAL (ms)",
             "ECG_Accel_LN_X_CAL (m/(s^2))", "ECG_Accel_LN_Y_CAL (m/(s^2))", "ECG_Accel_LN_Z_CAL (m/(s^2))",
             "ECG_Gyro_X_CAL (deg/s)", "ECG_Gyro_Y_CAL (deg/s)", "ECG_Gyro_Z_CAL (deg/s)", "ECG_GSR_Range_CAL (no_units)",
             "ECG_Gyro_X_RAW (no_units)"]
    lines = [",".join(names)] + [f"{10.0 * i},{1.6e12 + 10.0 * i},{1.6e12 + 1 + 10.0 * i},0,0,9.8,{i},0,0,1,{300 + i}"
                                 for i in range(N)]
    rec = read_both_ways(write(tmp_path / "ecg.csv", lines))
    assert rec.t_s[0] == pytest.approx(1.6e9)                   # the Unix time stamp
    np.testing.assert_allclose(rec.gyr[:, 0], np.radians(np.arange(N)))
    assert {"ECG_Timestamp_CAL (ms)", "ECG_TimestampSync_Unix_CAL (ms)", "ECG_Gyro_X_RAW (no_units)"} <= set(rec.extra)


def test_shimmer_error_after_the_unit_rows_names_the_line(tmp_path):
    lines = _shimmer_lines(format_row=True)
    fields = lines[6].split("\t")
    fields[8] = "abc"
    lines[6] = "\t".join(fields)
    p = write(tmp_path / "shimmer.csv", lines)
    with pytest.raises(RecordingError, match=re.escape(f"{p}:7:Shimmer_8A9D_Gyro_Y_CAL: not a number: 'abc'")):
        read_recording(p)


def test_sep_hint_declares_the_delimiter(tmp_path):
    # a quoted name holds a ";": without the hint the header would be split at it
    lines = ["sep=,", 'time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,"flags; bits"']
    lines += [f"{0.01 * i:.2f},{gyr_acc(i)[0][0]},0,0,0,0,9.8,1" for i in range(N)]
    p = write(tmp_path / "dot.csv", lines)
    rec = read_both_ways(p, **DECLARED)
    np.testing.assert_allclose(rec.gyr[:, 0], [gyr_acc(i)[0][0] for i in range(N)])
    np.testing.assert_array_equal(rec.extra["flags; bits"], 1.0)
    p = write(tmp_path / "semi.csv", ['"sep=;"', "time;gx;gy;gz;ax;ay;az"]
              + [f"{i * 10};0,5;0;0;0;0;9,81" for i in range(N)])
    rec = read_recording(p, time_unit="ms", **DECLARED)
    np.testing.assert_array_equal(rec.gyr[:, 0], 0.5)                   # the decimal comma of ';' files
    assert rec.acc[0, 2] == pytest.approx(9.81)


def test_percent_comment_lines_of_a_data_logger(tmp_path):
    lines = ["% logger firmware 2.1", "% sample rate: 100 Hz", "%", "time_ms,gx,gy,gz,ax,ay,az"]
    lines += [f"{10 * i},{0.1 * i:.1f},0,0,0,0,9.8" for i in range(N)]
    p = write(tmp_path / "log.csv", lines)
    rec = read_both_ways(p, **DECLARED)
    assert len(rec) == N and rec.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(rec.gyr[:, 0], 0.1 * np.arange(N))


EUROC_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")


def test_euroc_imu0_data_csv(tmp_path):
    # EuRoC/ASL imu0/data.csv: a "#" header, ns time stamps at 200 Hz, rad/s and m/s²
    lines = [EUROC_HEADER] + [f"{1403636579758555392 + 5_000_000 * i},{0.01 * i:.2f},0.14,0.02,8.1,-1.9,-0.6"
                              for i in range(N)]
    p = write(tmp_path / "data.csv", lines)
    rec = read_both_ways(p)
    assert len(rec) == N                                    # the first data row is data, not names
    np.testing.assert_allclose(rec.gyr[:, 0], 0.01 * np.arange(N))
    np.testing.assert_allclose(rec.acc[0], [8.1, -1.9, -0.6])
    assert rec.rate_hz == pytest.approx(200.0, rel=1e-12)             # from the integer steps, not float seconds
    assert rec.t_s[0] == pytest.approx(1403636579.758555392)


def test_hash_comment_before_data_with_other_fields_stays_a_comment(tmp_path):
    lines = ["# exported 2024-01-01, device 7", "time,gx,gy,gz,ax,ay,az"] + [f"{0.01 * i:.2f},1,2,3,0,0,9.8"
                                                                         for i in range(N)]
    rec = read_recording(write(tmp_path / "c.csv", lines), **DECLARED)
    assert len(rec) == N


@given(pre=st.lists(st.sampled_from(["// Xsens-like note", "# a comment, with a comma", "% logger line",
                                     "%", "#", ""]), max_size=4),
       hint=st.sampled_from([None, "sep=,", '"sep=,"']), units=st.booleans())
@examples(40)
def test_lines_around_the_header_do_not_change_the_data(tmp_path_factory, pre, hint, units):
    d = tmp_path_factory.mktemp("pre")
    body = [f"{0.01 * i:.2f},{gyr_acc(i)[0][0]},{gyr_acc(i)[0][1]},0.5,0.1,-0.2,9.8" for i in range(N)]
    header = "time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z"
    plain = read_recording(write(d / "plain.csv", [header] + body), **DECLARED)
    lines = ([hint] if hint else []) + pre + [header] + (["s,rad/s,rad/s,rad/s,m/s2,m/s2,m/s2"] if units else [])
    rec = read_both_ways(write(d / "pre.csv", lines + body), **({} if units else DECLARED))
    np.testing.assert_array_equal(rec.gyr, plain.gyr)
    np.testing.assert_array_equal(rec.t_s, plain.t_s)


def test_a_text_row_under_the_header_that_is_no_units_is_data(tmp_path):
    p = write(tmp_path / "t.csv", ["time,gx,gy,gz,ax,ay,az", "a,b,c,d,e,f,g", "0.01,1,2,3,0,0,9.8"])
    with pytest.raises(RecordingError, match=re.escape(f"{p}:2:gx: not a number: 'b'")):
        read_recording(p)


# ---------------------------------------------------------------------------------------------
# Column names and units
# ---------------------------------------------------------------------------------------------


def test_phyphox_single_sensor_file_is_refused_clearly(tmp_path):
    lines = ['"Time (s)","X (rad/s)","Y (rad/s)","Z (rad/s)"'] + [f"{0.01 * i:.3f},0.1,0.2,0.3" for i in range(N)]
    p = write(tmp_path / "Gyroscope.csv", lines)
    with pytest.raises(RecordingError) as info:
        read_recording(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: holds one sensor only (X, Y, Z in rad/s: gyroscope)")
    assert "together with the files of the other sensors" in msg and "read_session" in msg and "\n" not in msg
    p = write(tmp_path / "Accelerometer.csv", ['"Time (s)","X (m/s^2)","Y (m/s^2)","Z (m/s^2)"', "0,0,0,9.8"])
    with pytest.raises(RecordingError, match=re.escape(f"{p}: holds one sensor only (X, Y, Z in m/s2: accelerometer)")):
        read_recording(p)
    # newer phyphox versions name the sensor in each column
    p = write(tmp_path / "Gyroscope2.csv", ['"Time (s)","Gyroscope x (rad/s)","Gyroscope y (rad/s)","Gyroscope z (rad/s)"',
                                            "0,0.1,0.2,0.3"])
    with pytest.raises(RecordingError, match=re.escape(f"{p}: holds one sensor only (Gyroscope x (rad/s), Gyroscope y "
                                                       "(rad/s), Gyroscope z (rad/s): gyroscope)")):
        read_recording(p)
    p = write(tmp_path / "Accelerometer2.csv", ['"Time (s)","Acceleration x (m/s^2)","Acceleration y (m/s^2)",'
                                                '"Acceleration z (m/s^2)"', "0,0,0,9.8"])
    with pytest.raises(RecordingError, match=re.escape(f"{p}: holds one sensor only (Acceleration x (m/s^2), ")):
        read_recording(p)


def test_milliradians_per_second(tmp_path):
    lines = ["time,Gyroscope X [mrad/s],Gyroscope Y [mrad/s],Gyroscope Z [mrad/s],ax,ay,az"]
    lines += [f"{0.02 * i:.2f},{10 * i},-20,5,0,0,9.8" for i in range(N)]
    rec = read_recording(write(tmp_path / "tag.csv", lines))
    np.testing.assert_allclose(rec.gyr[:, 0], 0.01 * np.arange(N))
    np.testing.assert_allclose(rec.gyr[0, 1:], [-0.02, 0.005])
    rec = read_recording(write(tmp_path / "opt.csv", ["t,gx,gy,gz,ax,ay,az", "0,1000,0,0,0,0,9.8", "0.1,0,0,0,0,0,9.8"]),
                         gyr_unit="mrad/s", acc_unit="m/s2")
    assert rec.gyr[0, 0] == pytest.approx(1.0)


def test_two_columns_of_one_role_still_clash_unless_a_vendor_ranks_them(tmp_path):
    p = write(tmp_path / "two.csv", ["t,gx,gyr_x,gy,gz,ax,ay,az", "0,1,1,2,3,0,0,9.8"])
    with pytest.raises(RecordingError, match="columns 'gx' and 'gyr_x' both look like gyr_x"):
        read_recording(p)


# ---------------------------------------------------------------------------------------------
# Time columns, encodings, short rows
# ---------------------------------------------------------------------------------------------

CATS_HEADER = ("Date (UTC),Time (UTC),Accelerometer X [m/s²],Accelerometer Y [m/s²],Accelerometer Z [m/s²],"
               "Magnetometer X [µT],Magnetometer Y [µT],Magnetometer Z [µT],"
               "Gyroscope X [mrad/s],Gyroscope Y [mrad/s],Gyroscope Z [mrad/s],Temperature (imu) [°C]")


def _cats_lines(n=N):
    # a CATS tag at 25 Hz: date day first, time of day with microseconds, Latin-1 header
    return [CATS_HEADER] + [f"27.07.2016,16:29:{38 + (2500 + 40000 * i) // 1_000_000:02d}."
                            f"{(2500 + 40000 * i) % 1_000_000:06d},0.1,0.2,9.8,20,-5,40,{i},-20,5,12.5"
                            for i in range(n)]


def test_cats_tag_date_and_time_columns_latin1(tmp_path):
    p = write(tmp_path / "cats.csv", _cats_lines(), encoding="latin-1")
    rec = read_both_ways(p)
    assert len(rec) == N
    start = np.datetime64("2016-07-27T16:29:38.002500").astype("datetime64[us]").astype(np.int64) / 1e6
    assert rec.t_s[0] == pytest.approx(start, abs=1e-6)
    np.testing.assert_allclose(np.diff(rec.t_s), 0.04, atol=1e-6)
    assert rec.rate_hz == pytest.approx(25.0, rel=1e-5)
    np.testing.assert_allclose(rec.gyr[:, 0], 1e-3 * np.arange(N))            # mrad/s
    np.testing.assert_allclose(rec.mag[0], [20, -5, 40])
    assert rec.units["mag"] == "uT" and rec.units["acc"] == "m/s2"
    np.testing.assert_array_equal(rec.extra["Temperature (imu) [°C]"], 12.5)


def _cats_across_midnight(n, dated):
    """A CATS tag's rows at 25 Hz from 23:59:59.9, the date column dropped where not ``dated``."""
    lines = [CATS_HEADER if dated else CATS_HEADER.split(",", 1)[1]]
    day0 = np.datetime64("2016-07-27T23:59:59.900000", "us")
    for i in range(n):
        stamp = str(day0 + np.timedelta64(40000 * i, "us"))        # 2016-07-28T00:00:00.020000 ...
        day, clock = stamp.split("T")
        y, m, d = day.split("-")
        lines.append((f"{d}.{m}.{y}," if dated else "") + f"{clock},0.1,0.2,9.8,20,-5,40,{i},-20,5,12.5")
    return lines, day0.astype(np.int64) / 1e6


@pytest.mark.parametrize("dated", [False, True])
def test_time_of_day_crossing_midnight_goes_on_into_the_next_day(tmp_path, dated):
    lines, start = _cats_across_midnight(N, dated)
    assert any(",00:00:00.020000," in ln or ln.startswith("00:00:00.020000,") for ln in lines)
    p = write(tmp_path / "cats.csv", lines, encoding="latin-1")
    rec = read_both_ways(p)                     # in chunks of 7 too: the day carries over
    # without a date the first day is 1970-01-01; either way the steps stay 40 ms past midnight
    assert rec.t_s[0] == pytest.approx(start if dated else start % 86400.0, abs=1e-6)
    np.testing.assert_allclose(np.diff(rec.t_s), 0.04, atol=1e-6)
    assert rec.rate_hz == pytest.approx(25.0, rel=1e-5) and len(rec) == N


def test_time_of_day_going_back_across_midnight_is_a_step_back(tmp_path):
    lines, _ = _cats_across_midnight(N, dated=False)
    lines[3], lines[4] = lines[4], lines[3]          # 00:00:00.020000 before 23:59:59.980000
    p = write(tmp_path / "cats.csv", lines, encoding="latin-1")
    with pytest.raises(RecordingError, match=re.escape(f"{p}:5:Time (UTC): time does not increase")):
        read_recording(p, repeated_times="refuse")


def test_bad_time_of_day_names_line_column_and_value(tmp_path):
    lines = _cats_lines()
    lines[5] = lines[5].replace(",16:29:", ",16h29:")
    p = write(tmp_path / "cats.csv", lines, encoding="latin-1")
    with pytest.raises(RecordingError, match=re.escape(f"{p}:6:Time (UTC): not a date or time: '16h29:")):
        read_recording(p)
    lines = _cats_lines()
    lines[4] = lines[4].replace("27.07.2016", "27.07.20x6")
    p = write(tmp_path / "cats2.csv", lines, encoding="latin-1")
    with pytest.raises(RecordingError, match=re.escape(f"{p}:5:Date (UTC): not a date: '27.07.20x6'")):
        read_recording(p)


@pytest.mark.parametrize("stamp,step", [
    (lambda i: f"2024-03-01T10:00:00.{10 * i:03d}Z", 0.01),
    (lambda i: f"2024-03-01 12:00:00.{10 * i:03d}+02:00", 0.01),
    (lambda i: f"2024-03-01T10:00:{i:02d}", 1.0),
])
def test_iso8601_time_stamps(tmp_path, stamp, step):
    p = write(tmp_path / "iso.csv", ["timestamp,gx,gy,gz,ax,ay,az"] + [f"{stamp(i)},0,0,0,0,0,9.8" for i in range(N)])
    if step == 1.0:
        with pytest.warns(UnitWarning, match=r"the time stamps step 1 s \(1 Hz\), but the rate_hz option gives "
                                             r"100 Hz; .*pass rate_hz=1$"):
            rec = read_recording(p, rate_hz=100, **DECLARED)
    else:
        rec = read_both_ways(p, **DECLARED)
    assert rec.t_s[0] == pytest.approx(np.datetime64("2024-03-01T10:00:00").astype(np.int64))
    np.testing.assert_allclose(np.diff(rec.t_s), step, atol=1e-6)


def test_a_date_column_in_another_format_is_refused(tmp_path):
    lines = [_cats_lines()[0]] + [ln.replace("27.07.2016", "07/27/2016") for ln in _cats_lines()[1:]]
    p = write(tmp_path / "us.csv", lines, encoding="latin-1")
    with pytest.raises(RecordingError, match=re.escape(f"{p}:Date (UTC): the date column 'Date (UTC)' is not in a date "
                                                       "format coahrs reads (2016-07-27, 27.07.2016)")):
        read_recording(p)


@pytest.mark.parametrize("name,scale", [("time_ms", 1e-3), ("timestamp [ns]", 1e-9), ("Timestamp_Unix_CAL", 1e-3)])
def test_unix_time_with_the_unit_from_the_name(tmp_path, name, scale):
    t0 = 1_700_000_000.0
    raw = [int(round(t0 / scale)) + i * int(round(0.01 / scale)) for i in range(N)]     # exact integer steps
    p = write(tmp_path / "unix.csv", [f"{name},gx,gy,gz,ax,ay,az"] + [f"{r},0,0,0,0,0,9.8" for r in raw])
    rec = read_recording(p, **DECLARED)
    assert rec.t_s[0] == pytest.approx(t0)
    np.testing.assert_allclose(np.diff(rec.t_s), 0.01, atol=1e-6)
    assert rec.rate_hz == pytest.approx(100.0, rel=1e-9)


def test_rows_one_field_short_of_the_header(tmp_path):
    # the exporter drops the trailing empty cell of a last column that is never filled
    lines = ["time,gx,gy,gz,ax,ay,az,note"] + [f"{0.01 * i:.2f},{i},0,0,0,0,9.8" for i in range(N)]
    rec = read_both_ways(write(tmp_path / "short.csv", lines), **DECLARED)
    assert len(rec) == N and "note" not in rec.extra
    np.testing.assert_array_equal(rec.gyr[:, 0], np.arange(N))
    # a last line cut short in a file of full rows is still a truncated last line
    full = ["time,gx,gy,gz,ax,ay,az,note"] + [f"{0.01 * i:.2f},{i},0,0,0,0,9.8,1" for i in range(N)]
    p = write(tmp_path / "cut.csv", full[:-1] + [full[-1].rsplit(",", 1)[0]])
    with pytest.raises(RecordingError, match=re.escape(f"{p}:{N + 1}: truncated last line (7 of 8 fields)")):
        read_recording(p)
    # and a used column cannot go missing that way
    p = write(tmp_path / "noz.csv", ["time,gx,gy,gz,ax,ay,az"] + [f"{0.01 * i:.2f},{i},0,0,0,0" for i in range(N)])
    with pytest.raises(RecordingError, match=re.escape(f"{p}:") + r"\d+: (truncated last line|too few fields)"):
        read_recording(p)


def test_latin1_header_units(tmp_path):
    lines = ["t [s];Acc X [m/s²];Acc Y [m/s²];Acc Z [m/s²];Gyr X [°/s];Gyr Y [°/s];Gyr Z [°/s];Mag X [µT];Mag Y [µT];"
             "Mag Z [µT]"] + [f"{0.01 * i:.2f};0;0;9.8;{i};0;0;20;0;-40" for i in range(N)]
    rec = read_recording(write(tmp_path / "latin.csv", lines, encoding="latin-1"))
    np.testing.assert_allclose(rec.gyr[:, 0], np.radians(np.arange(N)))
    assert rec.units["mag"] == "uT"


def test_a_unit_error_says_the_unit_came_from_the_units_row(tmp_path):
    lines = ["time,gx,gy,gz,ax,ay,az", "s,rad/s,rad/s,rad/s,m/s2,m/s2,m/s2"]
    lines += [f"{0.01 * i:.2f},0,0,0,0,0,1.0" for i in range(N)]          # 1 "m/s²": g in truth
    with pytest.raises(RecordingError, match=r"accelerometer is in m/s2 \(units row\), but the data say g: .*"
                                             r"; pass acc_unit='g'$"):
        read_recording(write(tmp_path / "u.csv", lines))


def test_decimal_comma_beside_a_dotted_date(tmp_path):
    # a European export: ';' with decimal commas, and a date whose dots are no decimal points
    rows = [ln.split(",") for ln in _cats_lines()[1:]]
    lines = [CATS_HEADER.replace(",", ";")] + [";".join(r[:2] + [f.replace(".", ",") for f in r[2:]]) for r in rows]
    rec = read_both_ways(write(tmp_path / "eu.csv", lines, encoding="latin-1"))
    np.testing.assert_allclose(rec.acc[0], [0.1, 0.2, 9.8])
    np.testing.assert_array_equal(rec.extra["Temperature (imu) [°C]"], 12.5)
    np.testing.assert_allclose(np.diff(rec.t_s), 0.04, atol=1e-6)
