"""coahrs.body sessions: several sensors on one time base (files, prefixed columns, clocks, gaps),
and streamed one time step at a time (SessionObserver) equal to batch bit for bit."""

import re
from pathlib import Path

import numpy as np
import pytest

import coahrs
from coahrs.body import (Session, SessionError, SessionObserver, load_model, read_sensors, sensor_prefixes,
                         session_from_recordings, simulate_chain)
from coahrs.io import Recording, RecordingError
from coahrs.quaternion import quat_angle, quat_conj, quat_mul

from test_readers_xsens import MTW_COLUMNS, MTW_HEADER  # the MTw export's layout

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"


@pytest.fixture(scope="module")
def knee():
    return simulate_chain(load_model(MODELS / "knee.toml"), 60.0, 100.0, movement="varied", seed=2)


def _recording(chain, sensor, sel=slice(None), step=1, clock_s=0.0, stamps=True, mag=True):
    m = chain.sensors[sensor]
    idx = np.arange(len(chain))[sel][::step]
    return Recording(gyr=m.gyr[idx], acc=m.acc[idx], mag=m.mag[idx] if mag else None, rate_hz=chain.rate_hz / step,
                     reference=m.quat[idx], reference_frame=chain.frame, name=sensor,
                     t_s=chain.t_s[idx] + clock_s if stamps else None)


def test_shared_clock_different_rates_put_on_the_fastest_sensors_stamps(knee):
    thigh = _recording(knee, "thigh_imu", slice(100, 5000))
    shank = _recording(knee, "shank_imu", slice(0, 5900), step=2)          # 50 Hz, a longer stretch
    s = session_from_recordings({"shank": shank, "thigh": thigh})
    assert s.reference_sensor == "thigh" and s.rate_hz == 100.0
    assert s.sensors == ("shank", "thigh") and len(s) == 4900
    np.testing.assert_array_equal(s.t_s, knee.t_s[100:5000])
    np.testing.assert_array_equal(s.recordings["thigh"].gyr, knee.sensors["thigh_imu"].gyr[100:5000])
    # the 50 Hz sensor: its own samples where the stamps meet, the mean of its two neighbours between
    sh = s.recordings["shank"]
    g = knee.sensors["shank_imu"].gyr
    np.testing.assert_array_equal(sh.gyr[::2], g[100:5000:2])
    np.testing.assert_allclose(sh.gyr[1:-1:2], 0.5 * (g[100:4998:2] + g[102:5000:2]), rtol=0, atol=1e-12)
    # its reference attitude by slerp: within the noise-free truth to a fraction of the step's rotation
    err = np.rad2deg(quat_angle(quat_mul(quat_conj(knee.sensors["shank_imu"].quat[100:5000]), sh.reference)))
    assert err[::2].max() < 1e-6 and err.max() < 0.5
    assert s.clock_offsets_s == {"shank": 0.0, "thigh": 0.0} and s.clock_estimates == {}
    assert s.inputs("thigh")[0] is s.recordings["thigh"].gyr
    with pytest.raises(ValueError, match="no sensor 'hip' in the session"):
        s.inputs("hip")


@pytest.mark.parametrize("offset_s", [-2.0, -0.613, 1.25, 2.0])
def test_separate_clocks_estimated_from_the_rates(knee, offset_s):
    thigh = _recording(knee, "thigh_imu")
    shank = _recording(knee, "shank_imu", slice(300, 5500), clock_s=offset_s)
    s = session_from_recordings({"thigh": thigh, "shank": shank}, clock="estimate")
    assert abs(s.clock_offsets_s["shank"] - offset_s) < 0.01
    assert s.clock_offsets_s["thigh"] == 0.0
    assert s.clock_estimates["shank"].correlation > 0.8
    assert s.t_s[0] == pytest.approx(3.0, abs=0.011) and s.t_s[-1] == pytest.approx(54.99, abs=0.011)
    # on one clock again: the shank's reference attitude matches the truth at the session's stamps
    i = np.round(s.t_s * 100).astype(int)
    truth = knee.sensors["shank_imu"].quat[i]
    err = np.rad2deg(quat_angle(quat_mul(quat_conj(truth), s.recordings["shank"].reference)))
    assert np.median(err) < 1.0
    # given offsets instead
    given = session_from_recordings({"thigh": thigh, "shank": shank}, clock={"shank": offset_s})
    i = np.round(given.t_s * 100).astype(int)
    np.testing.assert_allclose(given.recordings["shank"].gyr, knee.sensors["shank_imu"].gyr[i], atol=1e-9)


def test_relative_orientation_and_estimate_of_a_session(knee):
    s = session_from_recordings({"thigh": _recording(knee, "thigh_imu"), "shank": _recording(knee, "shank_imu")})
    q = s.relative_orientation("thigh", "shank", frame="ENU")
    np.testing.assert_array_equal(q, coahrs.relative_orientation(s.inputs("thigh"), s.inputs("shank"),
                                                                 timestamps_s=s.t_s, frame="ENU"))
    est = s.estimate(frame="ENU")
    np.testing.assert_array_equal(q, quat_mul(quat_conj(est["thigh"]), est["shank"]))


def test_recordings_that_do_not_overlap(knee):
    a = _recording(knee, "thigh_imu", slice(0, 2000))
    b = _recording(knee, "shank_imu", slice(3000, 5000))
    with pytest.raises(SessionError, match=r"do not overlap in time \(a: 0\.000 s to 19\.990 s; b: 30\.000 s to "
                                           r"49\.990 s.*clock='estimate'"):
        session_from_recordings({"a": a, "b": b})


def test_without_time_stamps(knee):
    a = _recording(knee, "thigh_imu", slice(0, 3000), stamps=False)
    b = _recording(knee, "shank_imu", slice(0, 3000), stamps=False)
    s = session_from_recordings({"a": a, "b": b})
    np.testing.assert_allclose(s.t_s, np.arange(3000) / 100.0)
    short = _recording(knee, "shank_imu", slice(0, 2990), stamps=False)
    with pytest.raises(SessionError, match=r"a has 3000 samples and b 2990, and neither has time stamps"):
        session_from_recordings({"a": a, "b": short})
    slow = _recording(knee, "shank_imu", slice(0, 6000), step=2, stamps=False)
    with pytest.raises(SessionError, match=r"a is sampled at 100 Hz and b at 50 Hz, and neither has time stamps"):
        session_from_recordings({"a": a, "b": slow})
    # with clocks matched by the rates, lengths may differ
    later = _recording(knee, "shank_imu", slice(500, 2900), stamps=False)
    s = session_from_recordings({"a": a, "b": later}, clock="estimate")
    assert abs(s.clock_offsets_s["b"] + 5.0) < 0.01
    with pytest.raises(SessionError, match="a has time stamps and b none"):
        session_from_recordings({"a": _recording(knee, "thigh_imu"), "b": later})


def test_a_sensor_missing_for_a_stretch(knee):
    a = _recording(knee, "thigh_imu")
    b = _recording(knee, "shank_imu")
    b.gyr = b.gyr.copy()
    b.gyr[1200:1350] = np.nan
    with pytest.raises(SessionError, match=r"b is missing from 12\.000 s to 13\.490 s \(rows 1200\.\.1349 of the "
                                           r"session\).*missing='keep'"):
        session_from_recordings({"a": a, "b": b})
    s = session_from_recordings({"a": a, "b": b}, missing="keep")
    assert s.missing() == [("b", 1200, 1350)]
    # a gap in a sensor's stamps is not bridged by interpolation
    keep = np.r_[0:2000, 2100:len(knee)]
    c = Recording(gyr=knee.sensors["shank_imu"].gyr[keep], acc=knee.sensors["shank_imu"].acc[keep], mag=None,
                  rate_hz=100.0, t_s=knee.t_s[keep])
    with pytest.raises(SessionError, match=r"c is missing from 20\.000 s to 20\.990 s \(rows 2000\.\.2099"):
        session_from_recordings({"a": a, "c": c})
    s = session_from_recordings({"a": a, "c": c}, missing="keep")
    assert s.missing() == [("c", 2000, 2100)]
    np.testing.assert_array_equal(s.recordings["c"].gyr[[1999, 2100]], knee.sensors["shank_imu"].gyr[[1999, 2100]])


def test_bad_arguments(knee):
    a = _recording(knee, "thigh_imu")
    with pytest.raises(ValueError, match="non-empty dict"):
        session_from_recordings([a])
    with pytest.raises(ValueError, match=r"recordings\['a'\] must be a coahrs.io.Recording"):
        session_from_recordings({"a": (a.gyr, a.acc)})
    with pytest.raises(ValueError, match="reference must name a sensor"):
        session_from_recordings({"a": a}, reference="b")
    with pytest.raises(ValueError, match="clock must be 'shared', 'estimate'"):
        session_from_recordings({"a": a}, clock="ntp")
    with pytest.raises(ValueError, match="clock names 'z'"):
        session_from_recordings({"a": a}, clock={"z": 1.0})
    with pytest.raises(ValueError, match="missing must be"):
        session_from_recordings({"a": a}, missing="drop")
    n = len(knee)
    still = Recording(gyr=np.zeros((n, 3)), acc=np.tile([0, 0, 9.81], (n, 1)), mag=None, rate_hz=100.0,
                      t_s=knee.t_s)
    with pytest.raises(SessionError, match="clock='estimate': b hardly turns"):
        session_from_recordings({"a": a, "b": still}, clock="estimate")


def _write_csv(path, header, columns):
    with open(path, "w") as fh:
        fh.write(",".join(header) + "\n")
        for row in np.column_stack(columns):
            fh.write(",".join(f"{v:.9g}" for v in row) + "\n")


def test_read_one_file_per_sensor_and_one_file_of_prefixed_columns(tmp_path, knee):
    n = 1500
    t = knee.t_s[:n]
    g1, a1 = knee.sensors["thigh_imu"].gyr[:n], knee.sensors["thigh_imu"].acc[:n]
    g2, a2 = knee.sensors["shank_imu"].gyr[:n], knee.sensors["shank_imu"].acc[:n]
    axes = ["x", "y", "z"]
    # one file per sensor, the generic CSV layout (time in s, gyr rad/s, acc m/s²); the gyroscope's
    # unit is named, as the thigh's linear acceleration in gait leaves it undecided by the data
    for name, g, a, shift in (("thigh", g1, a1, 0.0), ("shank", g2, a2, 0.005)):
        _write_csv(tmp_path / f"{name}.csv", ["time"] + [f"gyr_{k}_rad_s" for k in axes] + [f"acc_{k}_m_s2" for k in axes],
                   [t + shift, g, a])
    s = read_sensors({"thigh": tmp_path / "thigh.csv", "shank": tmp_path / "shank.csv"})
    assert isinstance(s, Session) and len(s) == n - 1
    np.testing.assert_allclose(s.recordings["thigh"].gyr, g1[1:], atol=1e-8)
    np.testing.assert_allclose(s.recordings["shank"].gyr, 0.5 * (g2[:-1] + g2[1:]), atol=1e-8)
    # one file, a prefix per sensor, the shank's gyroscope in deg/s by the unit in its names
    header = (["time"] + [f"thigh_gyr_{k}_rad_s" for k in axes] + [f"thigh_acc_{k}_m_s2" for k in axes]
              + [f"shank_gyr_{k}_deg_s" for k in axes] + [f"shank_acc_{k}_m_s2" for k in axes] + ["temperature"])
    _write_csv(tmp_path / "both.csv", header, [t, g1, a1, np.rad2deg(g2), a2, np.full(n, 21.5)])
    assert set(sensor_prefixes(tmp_path / "both.csv")) == {"thigh", "shank"}
    s = read_sensors(tmp_path / "both.csv")
    assert s.sensors == ("thigh", "shank") and len(s) == n
    np.testing.assert_allclose(s.recordings["shank"].gyr, g2, atol=1e-7)
    np.testing.assert_allclose(s.recordings["thigh"].acc, a1, atol=1e-6)
    assert read_sensors(tmp_path / "both.csv", sensors=["shank"]).sensors == ("shank",)
    with pytest.raises(RecordingError, match="no columns of sensor 'hip'"):
        read_sensors(tmp_path / "both.csv", sensors=["hip"])
    with pytest.raises(RecordingError, match="no columns with a sensor prefix"):
        read_sensors(tmp_path / "thigh.csv")
    with pytest.raises(ValueError, match="gyr_unit is taken from the prefixed column names"):
        read_sensors(tmp_path / "both.csv", gyr_unit="deg/s")


# ---------------------------------------------------------------------------------------------
# Vendors' exports of several devices: a folder of Xsens MT Manager files, a Shimmer Consensys CSV

# The MTw (Awinda) export of MT Manager 2019: "// " header lines with the device ID, tab-separated
# columns with empty date/UTC cells and the orientation as Mat[i][j], a file per device named
# MT_<station>_<trial>-<part>_<DeviceID>.txt (the layout of OpenSim's OpenSense example data, as in
# test_readers_xsens: MTW_HEADER, MTW_COLUMNS); here with a simulated knee's signals (rad/s, m/s², a.u.).


def _mtw_file(path, chain, sensor, n, device=None, rate="100.0Hz"):
    m = chain.sensors[sensor]
    header = [h.replace("100.0Hz", rate) for h in MTW_HEADER]
    lines = header[:1] + ([f"// Device ID: {device}"] if device else []) + header[1:] + ["\t".join(MTW_COLUMNS)]
    for i in range(n):
        row = [f"{472 + i:05d}"] + [""] * 13
        row += [f"{v:.7f}" for v in (*m.acc[i], *m.gyr[i], *m.mag[i], 0.0, 0.0, 0.0)]
        row += [f"{v:.6f}" for v in np.eye(3).ravel()]
        lines.append("\t".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_folder_of_mt_manager_exports_is_a_session_of_its_devices(tmp_path, knee):
    n = 600
    folder = tmp_path / "trial"
    folder.mkdir()
    _mtw_file(folder / "MT_012005D6_009-001_00B421E6.txt", knee, "thigh_imu", n, "00B421E6")
    _mtw_file(folder / "MT_012005D6_009-001_00B421ED.txt", knee, "shank_imu", n)    # the ID from the name
    (folder / "notes.txt").write_text("knee trial, subject 3\n")                      # not an export: skipped
    s = read_sensors(folder)
    assert s.sensors == ("00B421E6", "00B421ED") and len(s) == n and s.rate_hz == 100.0
    np.testing.assert_allclose(s.t_s, (472 + np.arange(n)) / 100.0)                # PacketCounter at the rate
    np.testing.assert_allclose(s.recordings["00B421E6"].gyr, knee.sensors["thigh_imu"].gyr[:n], atol=1e-6)
    np.testing.assert_allclose(s.recordings["00B421ED"].acc, knee.sensors["shank_imu"].acc[:n], atol=1e-6)
    assert s.recordings["00B421ED"].units == {"gyr": "rad/s", "acc": "m/s2", "mag": "a.u."}
    # the user's names for the devices, or some of them
    s = read_sensors(folder, sensors={"00B421E6": "thigh", "00B421ED": "shank"})
    assert s.sensors == ("thigh", "shank")
    np.testing.assert_allclose(s.recordings["shank"].gyr, knee.sensors["shank_imu"].gyr[:n], atol=1e-6)
    assert read_sensors(folder, sensors=["00B421ED"]).sensors == ("00B421ED",)
    with pytest.raises(RecordingError, match=re.escape(f"{folder}: no export of device '00B421EE' (devices: "
                                                       "00B421E6, 00B421ED)")):
        read_sensors(folder, sensors=["00B421EE"])
    with pytest.raises(ValueError, match="sensors gives the name 'leg' to several device IDs: 00B421E6, 00B421ED"):
        read_sensors(folder, sensors={"00B421E6": "leg", "00B421ED": "leg"})


def test_a_folder_mixing_recordings_or_devices_is_refused_saying_which(tmp_path, knee):
    def folder_of(name, *files):
        f = tmp_path / name
        f.mkdir()
        for fname, sensor, kw in files:
            _mtw_file(f / fname, knee, sensor, 200, **kw)
        return f

    f = folder_of("two", ("MT_012005D6_009-001_00B421E6.txt", "thigh_imu", {}),
                  ("MT_012005D6_010-001_00B421ED.txt", "shank_imu", {}))
    with pytest.raises(RecordingError, match=re.escape(
            f"{f}: holds the exports of several recordings (MT_012005D6_009-001: 00B421E6; MT_012005D6_010-001: "
            "00B421ED); give one recording's files as a dict {sensor: path}, or one folder per recording")):
        read_sensors(f)
    f = folder_of("rates", ("MT_012005D6_009-001_00B421E6.txt", "thigh_imu", {}),
                  ("MT_012005D6_009-001_00B421ED.txt", "shank_imu", {"rate": "60.0Hz"}))
    with pytest.raises(RecordingError, match=re.escape(
            f"{f}: its exports have different update rates (00B421E6: 100 Hz, 00B421ED: 60 Hz)")):
        read_sensors(f)
    f = folder_of("twice", ("MT_012005D6_009-001_00B421E6.txt", "thigh_imu", {}),
                  ("thigh.txt", "thigh_imu", {"device": "00B421E6"}))
    with pytest.raises(RecordingError, match=re.escape(f"{f}: holds two exports of device 00B421E6 (")):
        read_sensors(f)
    f = folder_of("anonymous", ("thigh.txt", "thigh_imu", {}))
    with pytest.raises(RecordingError, match=re.escape(f"{f / 'thigh.txt'}: an MT Manager export without a device ID")):
        read_sensors(f)
    f = tmp_path / "empty"
    f.mkdir()
    (f / "notes.txt").write_text("nothing\n")
    with pytest.raises(RecordingError, match=re.escape(f"{f}: no Xsens MT Manager export in it (looked at notes.txt")):
        read_sensors(f)


def _consensys_lines(chain, n, devices):
    """A Consensys export of several Shimmer3 devices (its layout: the "sep=<tab>" line, a row of
    device names, the signal names <Device>_<Signal>_CAL, a row of formats and one of units; every
    line ends with the delimiter; as in test_readers_layouts' one-device fixture)."""
    sig = (["Timestamp_Unix_CAL", "TimestampSync_Unix_CAL"] + [f"Accel_LN_{a}_CAL" for a in "XYZ"]
           + [f"Accel_WR_{a}_CAL" for a in "XYZ"] + [f"Gyro_{a}_CAL" for a in "XYZ"] + [f"Mag_{a}_CAL" for a in "XYZ"])
    units = ["ms", "ms"] + ["m/(s^2)"] * 6 + ["deg/s"] * 3 + ["local_flux*"] * 3
    lines = ['"sep=\t"', "\t".join(d for d in devices for _ in sig) + "\t",
             "\t".join(f"{d}_{x}" for d in devices for x in sig) + "\t",
             "\t".join("CAL" for _ in devices for _ in sig) + "\t", "\t".join(units * len(devices)) + "\t"]
    for i in range(n):
        row = []
        for k, (d, sensor) in enumerate(devices.items()):
            m = chain.sensors[sensor]
            t_ms = 1469636978000.0 + 10.0 * i + 3.0 * k          # each device's own clock reading
            row += [f"{t_ms:.3f}", f"{t_ms + 1000.0:.3f}"] + [f"{v:.6f}" for v in m.acc[i]]
            row += [f"{v + 0.05:.6f}" for v in m.acc[i]] + [f"{v:.6f}" for v in np.degrees(m.gyr[i])]
            row += [f"{v:.6f}" for v in m.mag[i]]
        lines.append("\t".join(row) + "\t")
    return lines


def test_a_shimmer_consensys_export_of_several_devices_is_a_session(tmp_path, knee):
    n = 400
    p = tmp_path / "Session1_Shimmer_8665_Shimmer_8A2B_Calibrated_SD.csv"
    p.write_text("\n".join(_consensys_lines(knee, n, {"Shimmer_8665": "thigh_imu", "Shimmer_8A2B": "shank_imu"}))
                 + "\n")
    assert set(sensor_prefixes(p)) == {"Shimmer_8665", "Shimmer_8A2B"}
    assert sensor_prefixes(p)["Shimmer_8665"]["acc_x"] == "Shimmer_8665_Accel_LN_X_CAL"     # low noise first
    assert sensor_prefixes(p)["Shimmer_8A2B"]["time"] == "Shimmer_8A2B_Timestamp_Unix_CAL"
    s = read_sensors(p, sensors={"Shimmer_8665": "thigh", "Shimmer_8A2B": "shank"})
    assert s.sensors == ("thigh", "shank") and s.rate_hz == pytest.approx(100.0)
    # the thigh's own stamps (Unix ms → s), the shank's 3 ms later on them: interpolated 3 ms back
    np.testing.assert_allclose(s.t_s - s.t_s[0], 0.01 * np.arange(len(s)), atol=1e-6)
    assert s.t_s[0] == pytest.approx(1469636978.01)
    np.testing.assert_allclose(s.recordings["thigh"].gyr, knee.sensors["thigh_imu"].gyr[1:len(s) + 1], atol=1e-6)
    np.testing.assert_allclose(s.recordings["thigh"].acc, knee.sensors["thigh_imu"].acc[1:len(s) + 1], atol=1e-6)
    g = knee.sensors["shank_imu"].gyr
    # (to the float64 resolution of Unix seconds, 0.2 µs, in the interpolation weights)
    np.testing.assert_allclose(s.recordings["shank"].gyr, 0.7 * g[1:len(s) + 1] + 0.3 * g[:len(s)], atol=5e-5)
    assert s.recordings["shank"].units["mag"] == "local_flux*"
    # read alone, the file is refused: two devices, no telling which one is meant
    with pytest.raises(RecordingError, match="both look like"):
        coahrs.io.read_recording(p)


def _samples(session, i):
    return {n: tuple(None if v is None else v[i] for v in session.inputs(n)) for n in session.sensors}


def test_streaming_equals_batch_and_resumes_bit_for_bit(knee):
    n = 1500
    s = session_from_recordings({"thigh": _recording(knee, "thigh_imu", slice(0, n)),
                                 "shank": _recording(knee, "shank_imu", slice(0, n))})
    batch = s.estimate(frame="ENU")
    rel = s.relative_orientation("thigh", "shank", frame="ENU")
    dt = coahrs.observer.time_steps(s.t_s)
    obs = SessionObserver(s.sensors, frame="ENU")
    got = {k: np.empty((n, 4)) for k in s.sensors}
    got_rel = np.empty((n, 4))
    saved = None
    for i in range(n):
        q = obs.update(_samples(s, i), dt_s=dt[i])
        for k in s.sensors:
            got[k][i] = q[k]
        got_rel[i] = obs.relative("thigh", "shank")
        if i == 700:
            saved = obs.state
    for k in s.sensors:
        np.testing.assert_array_equal(got[k], batch[k])
    np.testing.assert_array_equal(got_rel, rel)
    # a fresh observer from the saved state resumes exactly
    again = SessionObserver(s.sensors, frame="ENU")
    again.state = saved
    for i in range(701, n):
        q = again.update(_samples(s, i), dt_s=dt[i])
    np.testing.assert_array_equal(q["shank"], batch["shank"][-1])
    np.testing.assert_array_equal(again.relative("thigh", "shank"), rel[-1])
    # and in blocks
    blocks = SessionObserver(s.sensors, frame="ENU")
    first = blocks.process({k: tuple(None if v is None else v[:600] for v in s.inputs(k)) for k in s.sensors},
                           dt_s=dt[:600])
    rest = blocks.process({k: tuple(None if v is None else v[600:] for v in s.inputs(k)) for k in s.sensors},
                          dt_s=dt[600:])
    np.testing.assert_array_equal(np.vstack([first["thigh"], rest["thigh"]]), batch["thigh"])


def test_streaming_bad_input():
    with pytest.raises(ValueError, match="sensors must be a list"):
        SessionObserver("thigh")
    with pytest.raises(ValueError, match="distinct"):
        SessionObserver(["a", "a"])
    obs = SessionObserver(["a", "b"], rate_hz=100.0)
    one = (np.zeros(3), np.array([0, 0, 9.81]), None)
    with pytest.raises(ValueError, match="samples lacks 'b'"):
        obs.update({"a": one})
    with pytest.raises(ValueError, match="samples names 'c'"):
        obs.update({"a": one, "b": one, "c": one})
    with pytest.raises(ValueError, match=r"samples\['b'\] must be"):
        obs.update({"a": one, "b": np.zeros(3)})
    with pytest.raises(ValueError, match="one saved state per sensor"):
        obs.state = {"a": obs.state["a"]}
    with pytest.raises(ValueError, match="no sensor 'c'"):
        obs.relative("a", "c")
    with pytest.raises(ValueError, match="offline"):
        SessionObserver(["a"], variant="offline")
    # a sensor without a sample this step (NaN) is skipped by its observer, the others go on
    obs.update({"a": one, "b": one})
    q = obs.update({"a": one, "b": (np.full(3, np.nan), np.full(3, np.nan), None)})
    assert np.all(np.isfinite(q["a"])) and np.all(np.isfinite(q["b"]))


def test_prefixed_columns_with_a_time_column_per_sensor(tmp_path, knee):
    """Two loggers merged into one file, each with its own clock column (in ms, by its name), and a
    device name with underscores as prefix: the longest prefix that leaves a known name wins."""
    n = 1200
    t = knee.t_s[:n]
    g1, a1 = knee.sensors["thigh_imu"].gyr[:n], knee.sensors["thigh_imu"].acc[:n]
    g2, a2 = knee.sensors["shank_imu"].gyr[:n], knee.sensors["shank_imu"].acc[:n]
    axes = ["x", "y", "z"]
    header = (["unit_A_time_ms"] + [f"unit_A_gyr_{k}_rad_s" for k in axes] + [f"unit_A_acc_{k}_m_s2" for k in axes]
              + ["unit_B_time_ms"] + [f"unit_B_gyr_{k}_rad_s" for k in axes] + [f"unit_B_acc_{k}_m_s2" for k in axes])
    _write_csv(tmp_path / "merged.csv", header, [1000 * t, g1, a1, 1000 * (t + 0.75), g2, a2])
    found = sensor_prefixes(tmp_path / "merged.csv")
    assert set(found) == {"unit_A", "unit_B"} and found["unit_B"]["time"] == "unit_B_time_ms"
    s = read_sensors(tmp_path / "merged.csv", clock="estimate")
    assert abs(s.clock_offsets_s["unit_B"] - 0.75) < 0.01
    assert s.reference_sensor == "unit_A" and s.t_s[0] in (t[0], t[1])    # unit_A's clock, in seconds
    np.testing.assert_allclose(np.diff(s.t_s), 0.01, atol=1e-9)
    _write_csv(tmp_path / "twice.csv", ["time", "a_gyr_x", "a_Gyr_X", "a_gyr_y", "a_gyr_z", "a_acc_x", "a_acc_y",
                                        "a_acc_z"], [t, g1[:, 0], g1, a1])
    with pytest.raises(RecordingError, match=r"columns 'a_gyr_x' and 'a_Gyr_X' are both gyr_x of sensor 'a'"):
        read_sensors(tmp_path / "twice.csv")


def test_three_sensors_each_on_its_own_clock():
    leg = simulate_chain(load_model(MODELS / "leg.toml"), 60.0, 100.0, movement="varied", seed=2)
    clocks = {"thigh_imu": 0.0, "shank_imu": -1.4, "foot_imu": 0.9}
    recs = {n: _recording(leg, n, slice(100 * k, 5600 - 100 * k), clock_s=c)
            for k, (n, c) in enumerate(clocks.items())}
    s = session_from_recordings(recs, clock="estimate", reference="thigh_imu")
    for n, c in clocks.items():
        assert abs(s.clock_offsets_s[n] - c) < 0.01, n
    assert s.t_s[0] == pytest.approx(2.0, abs=0.011) and len(s.missing()) == 0
