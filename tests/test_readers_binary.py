"""The binary vendor formats read with no options (issue 14): APDM Opal HDF5, Axivity CWA, the
``.npz`` files of scikit-digital-health.

Every fixture is written here, with made-up numbers, in the vendor's layout:

* APDM: the HDF5 layout of Mobility Lab / Moveo exports as public readers of those files use it
  (skdh's ``skdh.io.ReadApdmH5``, NGMT's ``import_apdm_mobilitylab``, APDM's Matlab examples):
  version 5 ``/Sensors/<ID>/Accelerometer``, ``Gyroscope``, ``Magnetometer`` with ``Units``,
  ``Time`` in µs, ``/Sensors/<ID>/Configuration`` attributes ``Label 0`` (bytes) and ``Sample
  Rate``, ``/Processed/<ID>/Orientation``; version 4 ``CaseIdList``, ``MonitorLabelList``,
  ``/<case ID>/Calibrated/...`` and ``SampleRate``.
* CWA: Open Movement's ``cwa.h`` (the 1024-byte ``MD`` header block, the 512-byte ``AX`` data
  blocks with the packed time stamp ``YYYYYYMM MMDDDDDh hhhhmmmm mmssssss``, the rate code
  ``3200 / 2^(15 - code)`` Hz, the accelerometer scale ``2^(8 + n)`` per g and the gyroscope
  range ``8000 / 2^n`` deg/s in the light word, the axes/packing byte, the 16-bit checksum).
* skdh: the arrays ``skdh.io.ReadNumpyFile`` reads (``accel`` in g, ``gyro``, ``time`` in s, ``fs``).
"""

from __future__ import annotations

import struct
import subprocess
import sys
import zipfile

import h5py
import numpy as np
import pytest

from coahrs.io import RecordingError, UnitWarning, iter_recording, read_orientation, read_recording

from test_readers_layouts import read_both_ways  # whole and chunked, compared
from coahrs.sim import make_recording

G = 9.80665
T0_US = 1_709_287_200_000_000      # 2024-03-01 10:00:00 UTC in µs


def sensor_data(n, seed):
    """Made-up gyro (rad/s), specific force (m/s², +g on z) and field (µT) of one sensor."""
    rng = np.random.default_rng(seed)
    gyr = rng.normal(0.0, 0.5, (n, 3))
    acc = np.array([0.0, 0.0, G]) + rng.normal(0.0, 0.2, (n, 3))
    mag = np.array([20.0, 0.0, -45.0]) + rng.normal(0.0, 1.0, (n, 3))
    return gyr, acc, mag


# ---------------------------------------------------------------------------------------------
# APDM
# ---------------------------------------------------------------------------------------------


def write_apdm(path, sensors=(("1234", "Lumbar"),), n=50, rate=128, orientation=True):
    """An APDM v5 export of the ``sensors`` ``(ID, label)``, each of ``n`` samples at ``rate``."""
    with h5py.File(path, "w") as f:
        f.attrs["FileFormatVersion"] = np.int32(5)
        for k, (sid, label) in enumerate(sensors):
            gyr, acc, mag = sensor_data(n, seed=k)
            g = f.create_group(f"Sensors/{sid}")
            for key, values, unit in (("Accelerometer", acc, "m/s^2"), ("Gyroscope", gyr, "rad/s"),
                                      ("Magnetometer", mag, "\u00b5T")):
                g[key] = values.astype(np.float32)
                g[key].attrs["Units"] = np.bytes_(unit.encode())
            g["Temperature"] = np.full(n, 31.5, np.float32)
            g["Time"] = (T0_US + np.round(np.arange(n) * 1e6 / (rate or 128))).astype(np.uint64)
            conf = g.create_group("Configuration")
            conf.attrs["Label 0"] = np.bytes_(label)
            conf.attrs["Sample Rate"] = np.uint16(rate)
            conf.attrs["Timezone Offset"] = np.float32(1.0)
            if orientation:
                q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
                f[f"Processed/{sid}/Orientation"] = q.astype(np.float32)
    return path


def test_apdm_one_sensor_reads_with_no_options(tmp_path):
    p = write_apdm(tmp_path / "walk.h5")
    rec = read_both_ways(p)
    gyr, acc, mag = sensor_data(50, seed=0)
    assert rec.rate_hz == 128.0 and rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    np.testing.assert_allclose(rec.gyr, gyr.astype(np.float32))
    np.testing.assert_allclose(rec.acc, acc.astype(np.float32))
    np.testing.assert_allclose(rec.mag, mag.astype(np.float32))
    np.testing.assert_allclose(rec.t_s - rec.t_s[0], np.round(np.arange(50) * 1e6 / 128) / 1e6, atol=1e-6)
    assert rec.t_s[0] == T0_US / 1e6
    assert rec.reference is None and rec.gaps == []
    np.testing.assert_array_equal(rec.extra["orientation_w"], np.ones(50))
    np.testing.assert_array_equal(rec.extra["temperature"], np.full(50, 31.5))
    assert rec.name == "walk_Lumbar"


def test_apdm_is_told_from_broad_by_its_contents(tmp_path):
    # the same suffix as BROAD: "auto" asks the file
    rec = read_recording(write_apdm(tmp_path / "x.hdf5", orientation=False))
    assert "orientation_w" not in rec.extra and rec.rate_hz == 128.0
    with pytest.raises(RecordingError, match="not a BROAD trial"):
        with h5py.File(tmp_path / "other.h5", "w") as f:
            f["something"] = np.zeros(3)
        read_recording(tmp_path / "other.h5")


def test_apdm_several_sensors_need_one_named(tmp_path):
    p = write_apdm(tmp_path / "s.h5", sensors=(("1234", "Lumbar"), ("2345", "Left Foot"), ("3456", "Right Foot")))
    with pytest.raises(RecordingError) as err:
        read_recording(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: 3 sensors in the file: 'Lumbar' (ID 1234), 'Left Foot' (ID 2345), "
                          "'Right Foot' (ID 3456)"), msg
    assert msg.endswith("; pass sensor='Lumbar'"), msg
    gyr_left = sensor_data(50, seed=1)[0].astype(np.float32)
    for name in ("Left Foot", "left foot", "2345"):
        rec = read_both_ways(p, sensor=name)
        np.testing.assert_allclose(rec.gyr, gyr_left)
        assert rec.name == "s_Left Foot"
    with pytest.raises(RecordingError, match=r"no single sensor 'Head' in the file \(its sensors: 'Lumbar'"):
        read_recording(p, sensor="Head")
    with pytest.raises(ValueError, match="sensor must be the label or ID"):
        read_recording(p, sensor=" ")


def test_cli_names_the_sensor_option(tmp_path):
    p = write_apdm(tmp_path / "s.h5", sensors=(("1234", "Lumbar"), ("2345", "Sternum")))
    out = tmp_path / "o.csv"
    run = [sys.executable, "-m", "coahrs", "run", str(p), "-o", str(out)]
    r = subprocess.run(run, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and not out.exists()
    assert r.stderr.strip().splitlines()[-1] == (f"coahrs: error: {p}: 2 sensors in the file: 'Lumbar' (ID 1234), "
                                                 "'Sternum' (ID 2345); choose one by its label or ID; pass "
                                                 "--sensor Lumbar")
    r = subprocess.run(run + ["--sensor", "Sternum"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(read_orientation(out)["time_s"]) == 50


def test_sensor_is_refused_for_a_format_of_one_sensor(tmp_path):
    p = tmp_path / "r.npz"
    np.savez(p, accel=np.zeros((3, 3)), gyro=np.zeros((3, 3)), time=np.arange(3.0), fs=100.0)
    with pytest.raises(ValueError, match="a sensor can be chosen in apdm files only"):
        read_recording(p, sensor="Lumbar")


def _apdm_without(path, key):
    write_apdm(path)
    with h5py.File(path, "a") as f:
        del f[key]


@pytest.mark.parametrize("damage, message", [
    (lambda p: _apdm_without(p, "Sensors/1234/Gyroscope"), "sensor Lumbar: no /Sensors/1234/Gyroscope; coahrs "
                                                          "needs a gyroscope"),
    (lambda p: _apdm_without(p, "Sensors/1234/Configuration"), "no attribute 'Sample Rate' in /Sensors/1234/"),
    (lambda p: _apdm_without(p, "Sensors/1234"), "an APDM file without sensors"),
    (lambda p: write_apdm(p, rate=0), "attribute 'Sample Rate' of /Sensors/1234/Configuration is not a positive"),
])
def test_apdm_damaged_files(tmp_path, damage, message):
    p = tmp_path / "d.h5"
    damage(p)
    with pytest.raises(RecordingError) as err:
        read_recording(p)
    assert str(err.value).startswith(f"{p}: ") and message in str(err.value), str(err.value)


def test_apdm_sensor_group_name_that_is_not_utf8(tmp_path):
    """Regression (explore run, issue 12): a mutated byte in a sensor group's name made h5py give
    the name as bytes, and listing the sensors raised AttributeError; it is a RecordingError
    naming the file, read whole or in chunks."""
    p = write_apdm(tmp_path / "a.h5", sensors=(("1234", "Lumbar"),), n=12)
    with h5py.File(p, "a") as f:
        f["Sensors"].move("1234", b"\xbf234")
    for read in (read_recording, lambda q: list(iter_recording(q, chunk_samples=3))):
        with pytest.raises(RecordingError, match=r"a\.h5: the sensor group name '\\xbf234' is not UTF-8 text"):
            read(p)


def test_apdm_dataset_of_the_wrong_shape_or_type(tmp_path):
    p = write_apdm(tmp_path / "d.h5")
    with h5py.File(p, "a") as f:
        del f["Sensors/1234/Accelerometer"]
        f["Sensors/1234/Accelerometer"] = np.zeros((49, 3))
        del f["Processed/1234/Orientation"]
        f["Processed/1234/Orientation"] = np.zeros((50, 3))
    with pytest.raises(RecordingError, match=r"dataset /Sensors/1234/Accelerometer has shape \(49, 3\), "
                                             r"expected \(50, 3\)"):
        read_recording(p)
    with h5py.File(p, "a") as f:
        del f["Sensors/1234/Accelerometer"]
        f.create_group("Sensors/1234/Accelerometer")
    with pytest.raises(RecordingError, match="/Sensors/1234/Accelerometer is a group, not a dataset"):
        read_recording(p)


def test_apdm_time_going_back_is_named(tmp_path):
    p = write_apdm(tmp_path / "t.h5")
    with h5py.File(p, "a") as f:
        t = f["Sensors/1234/Time"][()]
        t[20:] -= np.uint64(1_000_000)
        f["Sensors/1234/Time"][...] = t
    with pytest.raises(RecordingError, match=r"column Time|Time"):
        read_recording(p, repeated_times="refuse")


def write_apdm_v4(path, sensors=(("SI-000111", "Lumbar"),), n=30, rate=128):
    """An APDM version 4 export: root attributes CaseIdList, MonitorLabelList (fixed-length byte
    strings), a group per case ID with the attribute SampleRate, Time (µs) and
    Calibrated/Accelerometers, Gyroscopes, Magnetometers, Orientation with their Units."""
    with h5py.File(path, "w") as f:
        f.attrs["FileFormatVersion"] = np.int32(4)
        f.attrs["CaseIdList"] = np.array([sid.encode() for sid, _ in sensors], dtype="S12")
        f.attrs["MonitorLabelList"] = np.array([label.encode() for _, label in sensors], dtype="S32")
        for k, (sid, _) in enumerate(sensors):
            gyr, acc, mag = sensor_data(n, seed=10 + k)
            g = f.create_group(sid)
            g.attrs["SampleRate"] = np.uint16(rate)
            g["Time"] = (T0_US + np.round(np.arange(n) * 1e6 / rate)).astype(np.uint64)
            for key, values, unit in (("Accelerometers", acc, "m/s^2"), ("Gyroscopes", gyr, "rad/s"),
                                      ("Magnetometers", mag, "\u00b5T")):
                g[f"Calibrated/{key}"] = values
                g[f"Calibrated/{key}"].attrs["Units"] = np.bytes_(unit.encode())
            g["Calibrated/Orientation"] = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return path


def test_apdm_version_4_reads_with_no_options(tmp_path):
    p = write_apdm_v4(tmp_path / "v4.h5", sensors=(("SI-000111", "Lumbar"), ("SI-000222", "Sternum")))
    with pytest.raises(RecordingError, match=r"2 sensors in the file: 'Lumbar' \(ID SI-000111\), 'Sternum'"):
        read_recording(p)
    rec = read_both_ways(p, sensor="Sternum")
    gyr, acc, mag = sensor_data(30, seed=11)
    assert rec.rate_hz == 128.0 and rec.units == {"gyr": "rad/s", "acc": "m/s2", "mag": "uT"}
    np.testing.assert_array_equal(rec.gyr, gyr)
    np.testing.assert_array_equal(rec.acc, acc)
    np.testing.assert_array_equal(rec.mag, mag)
    assert rec.t_s[0] == T0_US / 1e6 and "orientation_w" in rec.extra


def test_apdm_units_attribute_is_followed(tmp_path):
    p = write_apdm_v4(tmp_path / "u.h5")
    with h5py.File(p, "a") as f:
        f["SI-000111/Calibrated/Gyroscopes"].attrs["Units"] = np.bytes_(b"deg/s")
        f["SI-000111/Calibrated/Accelerometers"].attrs["Units"] = np.bytes_(b"furlong/fortnight")
    with pytest.raises(RecordingError, match=r"dataset /SI-000111/Calibrated/Accelerometers is in "
                                             r"'furlong/fortnight', not an? accelerometer unit"):
        read_recording(p)
    rec = read_recording(p, acc_unit="m/s2")
    np.testing.assert_allclose(rec.gyr, np.deg2rad(sensor_data(30, seed=10)[0]))


# ---------------------------------------------------------------------------------------------
# Axivity CWA
# ---------------------------------------------------------------------------------------------

def cwa_timestamp(year, month, day, hour, minute, second) -> int:
    """cwa.h's packed time stamp: (MSB) YYYYYYMM MMDDDDDh hhhhmmmm mmssssss (LSB), year - 2000."""
    return ((year - 2000) << 26) | (month << 22) | (day << 17) | (hour << 12) | (minute << 6) | second


def cwa_header(hardware=0x64, rate_code=10, sensor_config=0x02) -> bytes:
    """The 1024-byte header block: "MD", length 1020, hardware type (0x64 AX6, 0x17 AX3), device
    and session IDs, logging start and end, sensor configuration (AX6: gyro range code),
    sampling rate code, firmware revision, blank annotation."""
    b = bytearray(1024)
    b[0:2] = b"MD"
    struct.pack_into("<HBHI", b, 2, 1020, hardware, 1234, 42)
    struct.pack_into("<II", b, 13, cwa_timestamp(2024, 3, 1, 10, 0, 0), cwa_timestamp(2024, 3, 2, 10, 0, 0))
    b[35], b[36], b[41] = sensor_config, rate_code, 48
    b[64:512] = b" " * 448
    b[512:] = b"\xff" * 512
    return bytes(b)


def cwa_block(seq, raw, *, axes, rate_code=10, accel_shift=3, gyro_code=2, offset=0, second=0) -> bytes:
    """A 512-byte data block of the int16 samples ``raw`` (n, axes), unpacked (gyro first for an
    AX6); its whole-second time stamp ``second`` after 10:00:00 belongs to sample ``offset``."""
    b = bytearray(512)
    b[0:2] = b"AX"
    struct.pack_into("<HHIII", b, 2, 508, 0, 42, seq, cwa_timestamp(2024, 3, 1, 10, 0, second))
    light = (accel_shift << 13) | ((gyro_code if axes == 6 else 0) << 10) | 100
    struct.pack_into("<HHBB", b, 18, light, 300, 0, 200)
    b[24], b[25] = rate_code, (axes << 4) | 2
    struct.pack_into("<hH", b, 26, offset, raw.shape[0])
    data = np.asarray(raw, "<i2").tobytes()
    b[30:30 + len(data)] = data
    total = sum(struct.unpack("<255H", bytes(b[:510]))) & 0xFFFF
    struct.pack_into("<H", b, 510, (-total) & 0xFFFF)
    return bytes(b)


def ax6_raw(n_blocks=3):
    """Raw AX6 samples, 40 a block: gyro (16.384 per deg/s at ±2000 deg/s), accel (2048 per g)."""
    k = np.arange(40 * n_blocks)
    gyro = np.column_stack([1000 + k, -500 + 0 * k, 3 * k])
    accel = np.column_stack([0 * k, 100 + 0 * k, 2048 + 0 * k])
    return np.column_stack([gyro, accel])


def write_ax6(path, n_blocks=3):
    raw = ax6_raw(n_blocks)
    # at 100 Hz, 40 samples a block: block k starts 0.4 k s after 10:00:00
    blocks = [cwa_block(k, raw[40 * k:40 * (k + 1)], axes=6, second=(40 * k) // 100, offset=-((40 * k) % 100))
              for k in range(n_blocks)]
    path.write_bytes(cwa_header() + b"".join(blocks))
    return path


def needs_cwa_package():
    pytest.importorskip("cwa_reader_rs", reason="the CWA reader package cwa-reader-rs (coahrs[cwa]) is not installed")


def test_ax6_reads_with_no_options(tmp_path):
    needs_cwa_package()
    p = write_ax6(tmp_path / "wrist.cwa")
    rec = read_both_ways(p)
    raw = ax6_raw()
    assert rec.rate_hz == 100.0 and len(rec) == 120
    np.testing.assert_allclose(rec.gyr, np.deg2rad(raw[:, :3] / (32768 / 2000)), rtol=1e-6)
    np.testing.assert_allclose(rec.acc, raw[:, 3:] / 2048 * G, rtol=1e-6)
    t_start = 1_709_287_200.0      # the device clock, 2024-03-01 10:00:00, as seconds since 1970
    np.testing.assert_allclose(rec.t_s, t_start + np.arange(120) / 100, atol=1e-6)
    assert rec.gaps == [] and rec.mag is None
    assert set(rec.extra) == {"temperature", "light", "battery"}


def test_ax3_without_gyroscope_is_refused(tmp_path):
    needs_cwa_package()
    p = tmp_path / "ax3.cwa"
    raw = np.tile([0, 0, 256], (80, 1))       # accelerometer only, 80 samples a block, 256 per g
    p.write_bytes(cwa_header(hardware=0x17, sensor_config=0)
                  + b"".join(cwa_block(k, raw, axes=3, accel_shift=0, offset=-80 * k % 100, second=80 * k // 100)
                             for k in range(2)))
    with pytest.raises(RecordingError, match=f"^{p}: the recording has no gyroscope"):
        read_recording(p)


def _damage(data, at, value):
    b = bytearray(data)
    b[at:at + len(value)] = value
    return bytes(b)


@pytest.mark.parametrize("change, message", [
    (lambda b: _damage(b, 1024 + 512 + 100, b"\x01\x02"), "data block 2 (byte 1536) fails its checksum"),
    (lambda b: _damage(b, 1024, b"XX"), "data block 1 (byte 1024) is not a data block ('AX')"),
    (lambda b: b[:1024 + 700], "cut in the middle of a data block"),
    (lambda b: b[:1024], "a CWA file without data blocks"),
    (lambda b: b"PK" + b[2:], "not a CWA file"),
    (lambda b: _damage(b, 1024 + 25, b"\x72"), "not a readable CWA file"),    # checksum fixed below
])
def test_cwa_damaged_files(tmp_path, change, message):
    needs_cwa_package()
    data = change(write_ax6(tmp_path / "a.cwa").read_bytes())
    if "readable" in message:              # a valid checksum over a block the reader cannot decode
        b = bytearray(data)
        total = sum(struct.unpack("<255H", bytes(b[1024:1024 + 510]))) & 0xFFFF
        struct.pack_into("<H", b, 1024 + 510, (-total) & 0xFFFF)
        data = bytes(b)
    p = tmp_path / "d.cwa"
    p.write_bytes(data)
    with pytest.raises(RecordingError) as err:
        read_recording(p)
    assert str(err.value).startswith(f"{p}: ") and message in str(err.value), str(err.value)


def test_cwa_without_the_package_names_it(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_package(name, *args, **kw):
        if name == "cwa_reader_rs":
            raise ImportError("No module named 'cwa_reader_rs'")
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_package)
    p = tmp_path / "a.cwa"
    p.write_bytes(cwa_header())
    with pytest.raises(RecordingError, match=r"needs the package cwa-reader-rs, which is not installed: "
                                             r"pip install cwa-reader-rs"):
        read_recording(p)


# ---------------------------------------------------------------------------------------------
# scikit-digital-health npz
# ---------------------------------------------------------------------------------------------


def moving_data(n, rate_hz, seed):
    """Gyro (rad/s) and specific force (m/s²) of a sensor turning smoothly (:mod:`coahrs.sim`):
    data that tell their units, where skdh's format does not declare the gyroscope's."""
    m = make_recording("random", duration_s=n / rate_hz, rate_hz=rate_hz, seed=seed, max_rate_dps=150.0)
    return m.gyr[:n].copy(), m.acc[:n].copy()


def write_skdh(path, n=40, fs=50.0, **changes):
    """An skdh data dictionary saved with numpy.savez: accel (g), gyro (rad/s), time (s), fs."""
    gyr, acc = moving_data(n, 50.0, seed=3)
    arrays = {"time": 1_709_287_200.0 + np.arange(n) / 50.0, "accel": acc / G, "gyro": gyr,
              "fs": None if fs is None else np.float64(fs), "temperature": np.full(n, 30.0)}
    arrays.update(changes)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


def test_skdh_npz_reads_with_no_options(tmp_path):
    rec = read_both_ways(write_skdh(tmp_path / "day1.npz"))
    gyr, acc = moving_data(40, 50.0, seed=3)
    assert rec.rate_hz == 50.0 and rec.units["gyr"] == "rad/s" and rec.units["acc"] == "m/s2"
    assert rec.unit_evidence["gyr"]["source"] == "inferred"       # skdh does not say: the turning of gravity
    np.testing.assert_allclose(rec.gyr, gyr, rtol=1e-12)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-12)
    np.testing.assert_allclose(rec.t_s, 1_709_287_200.0 + np.arange(40) / 50.0)
    np.testing.assert_array_equal(rec.extra["temperature"], np.full(40, 30.0))


def test_skdh_npz_of_skdh_cwa_reader_in_deg_s_is_warned_and_read_with_the_option(tmp_path):
    # skdh.io.ReadCwa gives gyro in deg/s, unlike the rest of skdh
    gyr = sensor_data(40, seed=3)[0]
    p = write_skdh(tmp_path / "ax6.npz", gyro=np.rad2deg(gyr) * 3)
    # made-up rates that do not turn gravity as it turns: nothing tells deg/s from mrad/s, and they are
    # too fast for rad/s (coahrs.io.units); three times too fast, their best fit is nearest mrad/s,
    # which the message names as its hint only
    with pytest.raises(RecordingError, match=r"cannot tell the gyroscope's unit \(deg/s or mrad/s; not rad/s\).*"
                                             r"the best fit is nearest mrad/s; .*; pass gyr_unit='mrad/s'$"):
        read_recording(p)
    np.testing.assert_allclose(read_recording(p, gyr_unit="deg/s").gyr, gyr * 3, rtol=1e-12)


def test_skdh_npz_without_fs_takes_the_rate_from_the_time_stamps(tmp_path):
    rec = read_recording(write_skdh(tmp_path / "r.npz", fs=None))
    assert rec.rate_hz == pytest.approx(50.0)


def test_skdh_and_coahrs_npz_are_told_apart(tmp_path):
    from coahrs.io import write_npz

    rec = read_recording(write_skdh(tmp_path / "s.npz"))
    write_npz(tmp_path / "c.npz", rec)
    again = read_recording(tmp_path / "c.npz")
    np.testing.assert_array_equal(again.gyr, rec.gyr)


@pytest.mark.parametrize("changes, message", [
    ({"gyro": None}, "the recording has no gyroscope (no array gyro)"),
    ({"gyro": np.zeros((39, 3))}, "array gyro has shape (39, 3), expected (40, 3)"),
    ({"time": np.array(["a"] * 40)}, "array time does not hold numbers"),
    ({"fs": np.float64(-1.0)}, "fs is not a positive number"),
])
def test_skdh_npz_damaged_files(tmp_path, changes, message):
    p = write_skdh(tmp_path / "d.npz", **changes)
    with pytest.raises(RecordingError) as err:
        read_recording(p, format="skdh")
    assert str(err.value).startswith(f"{p}: ") and message in str(err.value), str(err.value)


def test_skdh_npz_cut_short_is_a_recording_error(tmp_path):
    p = write_skdh(tmp_path / "c.npz")
    p.write_bytes(p.read_bytes()[:300])
    with pytest.raises(RecordingError, match="not a readable .npz file"):
        read_recording(p, format="skdh")
    assert not zipfile.is_zipfile(p)
