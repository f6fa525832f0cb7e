"""The public readers of recordings: :func:`read_recording`, :func:`iter_recording` and the
shortcuts :func:`read_broad`, :func:`read_npz`, :func:`example_recording`."""

from __future__ import annotations

from importlib import resources
from typing import Iterator, Mapping

import numpy as np

from ..arguments import positive
from .assembly import Assembler, concat
from .columns import ROLES, TIME_SCALE, canon_unit
from .recording import DEFAULT_CHUNK, Recording
from .registry import open_source
from .repeats import POLICIES

__all__ = ["reading_options", "read_recording", "iter_recording", "read_broad", "read_npz", "example_recording",
           "rate_option"]


def _norm_option(value, name, allowed):
    if value is None:
        return None
    canon = canon_unit(str(value))
    if canon not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return canon


def rate_option(rate_hz):
    """The ``rate_hz`` option as a float (None stays None); ValueError for anything but a positive number."""
    return None if rate_hz is None else positive("rate_hz", rate_hz)


def reading_options(rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times=None, sensor=None) -> dict:
    """The options of :func:`read_recording` checked and normalised, as the sources take them."""
    if sensor is not None and not (isinstance(sensor, str) and sensor.strip()):
        raise ValueError(f"sensor must be the label or ID of a sensor of the file; got {sensor!r}")
    rate_hz = rate_option(rate_hz)
    if columns is not None:
        if not isinstance(columns, Mapping):
            raise ValueError(f"columns must be a mapping from role to column name; got {columns!r}")
        unknown = [r for r in columns if r not in ROLES]
        if unknown:
            raise ValueError(f"unknown role(s) in columns: {', '.join(map(repr, unknown))} "
                             f"(known: {', '.join(ROLES)})")
        for r, c in columns.items():
            if isinstance(c, (int, np.integer)) and not isinstance(c, (bool, np.bool_)) and c < 0:
                raise ValueError(f"columns: the position of a column is counted from 0; got {r}={c!r}")
        columns = {r: int(c) if isinstance(c, (int, np.integer)) and not isinstance(c, (bool, np.bool_)) else str(c)
                   for r, c in columns.items()}
        dup = {c for c in columns.values() if list(columns.values()).count(c) > 1}
        if dup:
            raise ValueError(f"columns names the same column for several roles: {', '.join(map(repr, dup))}")
    if time_unit is not None and time_unit not in TIME_SCALE:
        raise ValueError(f"time_unit must be one of {', '.join(TIME_SCALE)}; got {time_unit!r}")
    if repeated_times is not None and repeated_times not in POLICIES:
        raise ValueError(f"repeated_times must be one of {', '.join(POLICIES)}; got {repeated_times!r}")
    return {"repeated_times": repeated_times,
            "rate_hz": rate_hz,
            "gyr_unit": _norm_option(gyr_unit, "gyr_unit", ("rad/s", "deg/s", "mrad/s")),
            "acc_unit": _norm_option(acc_unit, "acc_unit", ("m/s2", "g", "mg")),
            "columns": columns, "time_unit": time_unit,
            "sensor": sensor.strip() if sensor is not None else None}


def read_recording(path, *, format="auto", rate_hz=None, gyr_unit=None, acc_unit=None, columns=None,
                   time_unit=None, repeated_times=None, sensor=None) -> Recording:
    """Read a recording from a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.  A recording of one file per sensor (phyphox, Sensor Logger, MetaWear,
        x-IMU3) is read by :func:`coahrs.io.read_session` from its files or folder.
    format : {"auto", "csv", "xsens", "xsens_dot", "broad", "apdm", "cwa", "parquet", "npz", "skdh", "mind_monitor"}, default "auto"
        "auto" goes by the suffix: ``.csv``/``.tsv``/``.txt``/``.dat`` → an Xsens export if
        the text starts with ``//`` header lines (MT Manager) or Xsens DOT's information lines,
        or has ``PacketCounter`` / ``SampleTimeFine`` columns (MT Manager or DOT: see the
        Notes), else a Mind Monitor (Muse) export if it has ``TimeStamp``, ``Accelerometer_X``
        and a Muse column such as ``Delta_TP9`` (accelerometer in g, gyroscope in deg/s), else
        generic CSV; ``.h5``/``.hdf5`` → APDM if the file has a ``/Sensors``
        group, else BROAD; ``.cwa`` → Axivity CWA; ``.parquet`` → Parquet; ``.npz`` → skdh if
        the file has the arrays ``accel`` and ``time``, else npz.
    rate_hz : float, optional
        Nominal sampling rate.  Overrides the file's rate (Xsens ``Update Rate``, the metadata of
        Parquet and npz files, BROAD's ``sampling_rate``) and the rate inferred from the time
        stamps (1 / median of the first :data:`RATE_STEPS` steps, taken in the file's unit:
        integer Unix stamps in ns or ms give their exact steps).  Required when the file has
        neither a rate nor time stamps.  Time stamps, where present, are kept as they are.
    gyr_unit : {"rad/s", "deg/s", "mrad/s"}, optional
        Unit of the gyroscope columns in the file; converted to rad/s.  Overrides a unit in the
        column names (``gyr_x_deg_s``, ``gyr_x [deg/s]``, ``Gyroscope X [mrad/s]``) or in a row of
        units under the header.  Default: from the names or the units row (or the file's
        metadata), else what the data show (see Notes, *Units*); where neither tells it, a
        RecordingError naming this option (never a silent rad/s).
    acc_unit : {"m/s2", "g", "mg"}, optional
        Unit of the accelerometer columns; converted to m/s² (1 g = 9.80665 m/s²).  Default: from
        the names (``acc_x_g``), else what the data show (the norm at rest); where neither tells
        it, a RecordingError naming this option (never a silent m/s²).
    columns : mapping of str to str or int, optional
        Role → column name, or column position (an int, **counted from 0**: the first column is
        0), overriding the detection for these roles.  Roles: ``time``, ``gyr_x``, ``gyr_y``,
        ``gyr_z``, ``acc_x``..``acc_z``, ``mag_x``..``mag_z``, ``quat_w``..``quat_z`` (scalar
        first), ``mask`` and ``date`` (the date column of a text time-of-day column).  CSV,
        Xsens and Parquet only.  A text file without column names (its first line, after
        comment lines, holds numbers only) needs them: ``columns={"time": 0, "gyr_x": 1,
        "gyr_y": 2, "gyr_z": 3, "acc_x": 4, ...}`` (with ``time_unit``, or ``rate_hz`` instead of
        a time column); its other columns go to ``extra`` as ``column 7``, ...
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column.  Default: from the name (``time_ms``, ``timestamp_us``,
        ``time [s]``), else seconds.  (Xsens ``SampleTimeFine`` is 100 µs ticks in MT Manager
        exports, µs in Xsens DOT ones.)
    repeated_times : {"first", "mean", "refuse"}, optional
        What to do with samples whose time stamp repeats the latest one or goes back (see
        :mod:`coahrs.io.repeats`): ``"first"`` keeps the first sample of a repeated stamp,
        ``"mean"`` averages the samples of a repeated stamp; both drop the samples whose stamp
        goes back and warn (:class:`TimeStampWarning`) with the counts.  ``"refuse"``: a
        RecordingError at the first.  Default: ``"first"`` where they are a handful, at most 0.1 %
        of the rows (:data:`coahrs.io.repeats.HANDFUL`: a logger's occasional hiccup), else a
        RecordingError naming the lines and this option (a clock coarser than the sampling, or
        merged files, which dropping rows would hide).  Time columns of numbers or dates only; the
        Xsens counters must increase.
    sensor : str, optional
        The sensor to read, by its label (``"Lumbar"``, ``"Left Foot"``; exact, else ignoring
        case) or its ID, in a file of several sensors (APDM).  Required there: a file of several
        sensors without it is a RecordingError listing them.  Other formats refuse it
        (ValueError).

    Returns
    -------
    Recording
        ``gyr`` in rad/s, ``acc`` in m/s², ``t_s`` in seconds (or None), ``gaps`` listing the time
        steps over 1.5 nominal steps.

    Raises
    ------
    RecordingError
        For every problem with the file; the message starts with ``path:line:column:``.  Among
        them: a unit declared by the file (column names, units row, metadata) that the data
        contradict, with the evidence and the option that fixes it; a gyroscope or accelerometer
        whose unit nothing declares and whose data do not tell it (too short, too still, not the
        motion of one sensor: see Notes), with the evidence and ``gyr_unit`` / ``acc_unit``.
    ValueError
        For a bad option value.

    Warns
    -----
    UnitWarning
        Where the data contradict a unit given as an option (the option is trusted) or the time
        unit in effect (a time step of a second or more: "not in seconds?").
    TimeStampWarning
        Where repeated or backward time stamps were dropped or averaged (``repeated_times``).

    Notes
    -----
    **Units.**  The first :data:`RATE_STEPS` samples are checked by physics
    (:mod:`coahrs.io.units`): the accelerometer norm at rest is gravity in one unit (9.81 m/s²,
    1 g, 1000 mg); the gyroscope's unit is the one under which the integrated rate turns the
    direction of gravity (and of the magnetic field, where gravity alone does not turn) as the
    accelerometer (magnetometer) shows, slow movement included.  A declared unit the data
    contradict is refused (RecordingError); an option the data contradict is trusted with a
    UnitWarning; an undeclared unit is the data's where they are clear, else refused
    (RecordingError with the evidence and the option to pass): no unit is taken by default.
    The evidence needs data: for the accelerometer half a second at rest or a quarter of a
    second of samples, for the gyroscope movement, gravity (or the field) turning 3° or more
    over four windows free of linear acceleration (0.2 s at the shortest).  A recording shorter
    than that, or of a sensor lying still, needs its units declared (names, units row, or the
    options).
    ``Recording.unit_evidence`` says, per sensor, which unit came from where and the evidence;
    :func:`coahrs.io.inspect_recording` (``coahrs inspect``) shows it before anything runs.

    **APDM Opal HDF5** (Mobility Lab / Moveo exports, format versions 5 and 4; see
    :mod:`coahrs.io.apdm`).  ``/Sensors/<ID>/Gyroscope`` rad/s, ``Accelerometer`` m/s²,
    ``Magnetometer`` µT (or the dataset's ``Units`` attribute), ``Time`` µs since 1970 UTC, the
    rate from the ``Sample Rate`` attribute of ``/Sensors/<ID>/Configuration``, whose ``Label 0``
    names the sensor (version 4: ``/<case ID>/Calibrated/Gyroscopes``..., ``SampleRate``, the
    labels in ``MonitorLabelList``).  APDM's own attitude estimate (``/Processed/<ID>/Orientation``,
    scalar first) goes to ``extra`` (``orientation_w..z``), not to ``reference``: its earth frame
    is not one this reader could confirm.  ``Temperature`` and ``Barometer`` go to ``extra`` too.

    **Axivity CWA** (see :mod:`coahrs.io.cwa`).  Read through the package ``cwa-reader-rs``
    (``pip install 'coahrs[cwa]'``; without it, a RecordingError naming the pip command).
    Gyroscope deg/s and accelerometer g as the file scales them, converted; the rate from the
    sample-rate code of the data blocks; time stamps are the device's clock (no time zone) as
    seconds since 1970; ``temperature``, ``light``, ``battery`` go to ``extra``.  A data block
    that fails its checksum or is not a data block is refused (not skipped); an AX3 or an AX6
    recording the accelerometer only has no gyroscope and is refused, saying so.

    **scikit-digital-health ``.npz``** (see :mod:`coahrs.io.skdh_npz`).  ``accel`` g, ``gyro``
    what the data show (skdh's readers disagree: rad/s in its gait pipeline and APDM reader,
    deg/s from its Axivity reader); where they cannot tell, a RecordingError names
    ``gyr_unit``.  ``time`` seconds since 1970, ``fs`` the rate where present (else from the
    time stamps); other per-sample arrays go to ``extra``.

    **Xsens MT Manager exports.**  ``Acc_*`` is specific force in m/s², ``Gyr_*`` rad/s, ``Mag_*``
    arbitrary units normalised to the field at the factory (``units["mag"] = "a.u."``).  The rate
    comes from ``// Update Rate: 100.0Hz``; time from ``SampleTimeFine`` (100 µs ticks, 32-bit,
    unwrapped at 2³²) or else ``PacketCounter`` (16-bit, unwrapped at 65536) divided by the
    rate.  ``Quat_q0..q3`` (or ``Quat_w..z``; or ``Roll, Pitch, Yaw`` in degrees, ZYX) is the
    device's own estimate ``q_LS`` (sensor → local earth frame L, scalar first) and becomes
    ``reference``.  Its earth frame is the one named by a ``// Coordinate system:`` header line
    where the export has one, else **ENU**, the MTi's default local frame (MTi Family Reference
    Manual MT1600P, section 4.2.3: "By default, the local earth-fixed reference coordinate system
    L is defined as ... X positive to the East, Y positive to the North, Z positive when pointing
    up"; NED and NWU are alignment options of the device).

    **Xsens DOT exports** (Movella DOT app, DOT SDK; format ``xsens_dot``).  ``sep=,``, lines
    of device information (``DeviceTag:,bei``, ``FirmwareVersion:,1.6.0``, ``OutputRate:,60Hz``,
    ``StartTime:,...``; ``DOT Identifier:``, ``Tag name:``, ``Filter profile:``), a copyright
    line, then ``PacketCounter,SampleTimeFine,`` and the columns of the measurement mode.
    ``SampleTimeFine`` is µs (32-bit, unwrapped at 2³² µs), ``Acc_*`` m/s², ``Gyr_*`` deg/s,
    ``Mag_*`` arbitrary units; ``Quat_W..Z`` (or ``Euler_X..Z`` in degrees, ZYX) becomes
    ``reference`` in ENU; ``FreeAcc_*`` goes to ``extra``.  The rate comes from ``OutputRate:``,
    else from the time stamps.  An export of delta quantities (no ``Gyr_*``/``Acc_*``, but
    ``dq_W..dq_Z``, the orientation increment per sample, and ``dv[1]..dv[3]``, the velocity
    increment in m/s) is read as ``gyr`` = 2·log(dq) / Δt (the rotation vector of dq over the
    sample period Δt, rad/s) and ``acc`` = dv / Δt (m/s²), Δt = 1 / the rate (option, else
    ``OutputRate:``, else the SampleTimeFine step): exact where the angular velocity (for dv: the
    specific force) is constant over the interval that ends at the sample's stamp
    (:mod:`coahrs.io.xsens_dot`).  A file with Xsens counters and neither
    MT Manager's ``//`` lines nor DOT's information lines (removed by hand) is told by its
    columns (DOT's ``Euler_X``; MT Manager's ``Quat_q0``, ``Roll``, ``Mat[1][1]``, ``UTC_*``,
    ``StatusWord``, ``FreeAcc_E``) and by the step of ``SampleTimeFine`` per sample (5000 or
    more: DOT's µs, which record at 120 Hz or slower; less: MT Manager's 100 µs ticks at 2 Hz
    or faster).  Where these disagree or say nothing (no ``SampleTimeFine``, one row), the file
    is refused with a RecordingError that says so: pass ``format="xsens_dot"`` or
    ``format="xsens"``.

    **Generic CSV.**  One header line; delimiter comma, semicolon (with decimal comma where the
    numbers of the first data row have one), tab or whitespace, taken from the header line or from
    Excel's ``sep=,`` / ``"sep=;"`` hint on the first line (Xsens DOT, Shimmer), which then wins.
    Before the header: blank lines and comment lines starting with ``//``, ``#`` or ``%``, and a
    row of device names with no known column name (Shimmer).  A ``#`` line just before the first
    data row, with as many fields, is the header (EuRoC/ASL ``#timestamp [ns],w_RS_S_x [rad
    s^-1],...``).  Under the header, up to two rows without numbers that hold mostly units or
    ``CAL``/``RAW`` (Shimmer: ``ms``, ``m/(s^2)``, ``deg/s``, ``local_flux*``) give the unit of each
    column whose name has none.  Vendors' names: Shimmer ``<Device>_Gyro_X_CAL``,
    ``_Accel_LN_X_CAL`` (taken before ``_Accel_WR_X_CAL``, which goes to ``extra``),
    ``_Mag_X_CAL``, ``_Timestamp_Unix_CAL`` (ms, taken before ``_TimestampSync_Unix_CAL`` and
    ``_Timestamp_CAL``; ``_RAW`` columns are ADC counts and stay unrecognised), a unit in the name
    too (``..._CAL (m/(s^2))``); EuRoC ``w_RS_S_x``, ``a_RS_S_x``;
    ``Gyroscope X [mrad/s]``, ``Accelerometer X [m/s²]``, ``Magnetometer X [µT]`` (biologging
    tags); x-io NGIMU ``sensors.csv`` (``Time (s),Gyroscope X (deg/s),...,Accelerometer X
    (g),...,Magnetometer X (uT),...,Barometer (hPa)``) and x-IMU3 ``Inertial.csv`` (``Timestamp
    (us),Gyroscope X (deg/s),...,Accelerometer X (g),...``; its magnetometer is in another file:
    give both to :func:`coahrs.io.read_session` for 9D).  A file of one sensor's ``X (rad/s), Y
    (rad/s), Z (rad/s)`` or ``Time (s), Gyroscope x (rad/s), ...`` and nothing else (phyphox
    writes one file per sensor) is refused, saying to give it with the other sensors' files to
    :func:`coahrs.io.read_session`.  Time: a number in
    the unit of its name (``time_ms``, ``timestamp [ns]``, Unix time included), or text: ISO 8601
    (``2024-03-01T10:00:00.010Z``; UTC where no zone is given) or a ``Date`` column day first
    (``27.07.2016``) with a time-of-day column (``16:29:38.002500``), all as seconds since
    1970-01-01 UTC (float64: about 0.2 µs resolution today); a time of day without a date
    counts from midnight of 1970-01-01 and goes on past midnight into the next day
    (``23:59:59.990`` then ``00:00:00.010`` is a 20 ms step).  A ``Date`` column in another format
    (``07/27/2016``) is refused rather than dropped.  A file that is not UTF-8 is read as Latin-1
    (``m/s²``, ``µT`` in the header).  Names are matched case-insensitively, ignoring ``_``,
    spaces and dots, with an optional ``imu`` prefix; a quaternion ``q0..q3`` is scalar first.  Other numeric columns go
    to ``extra`` as float64 (text in one of them later in the file is an error, as in any column
    read).  Blank lines are skipped; every other row has the header's fields (a trailing
    delimiter is fine), an empty cell being a missing value (NaN); where every row of the start
    of the file is one field short and the header's last column is empty and plays no role, the
    exporter dropped a trailing empty cell and the rows are full.
    """
    opts = reading_options(rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times, sensor)
    src = open_source(path, format, opts)
    reader = Assembler(src, opts)
    rec = concat(list(reader.iterate(None, warn_prefix=False)))
    reader.check_time_unit(rec.t_s)
    return rec


def iter_recording(path, *, chunk_samples=DEFAULT_CHUNK, format="auto", rate_hz=None, gyr_unit=None,
                   acc_unit=None, columns=None, time_unit=None, repeated_times=None,
                   sensor=None) -> Iterator[Recording]:
    """Read a recording in consecutive chunks without loading the whole file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    chunk_samples : int, default 1_000_000
        Largest number of samples per chunk (CSV chunks can be a little shorter where the file
        has blank lines, Parquet chunks where a row group ends, any chunk where time stamps that
        repeat or go back are dropped or, ``repeated_times="mean"``, averaged: the last stamp of
        a chunk then waits for the next chunk).
    format, rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times, sensor
        As for :func:`read_recording` (by default, too many repeated time stamps are refused when
        the last chunk is read).

    Returns
    -------
    iterator of Recording
        Consecutive chunks: concatenating their arrays (and their ``gaps``, shifted by the
        chunk offsets) gives exactly :func:`read_recording`'s result.  Each chunk has its own
        slice of ``t_s``; ``rate_hz`` is the same for all chunks (inferred, if needed, from the
        first :data:`RATE_STEPS` time steps, read ahead).  A chunk's ``gaps`` may have index 0:
        the step from the previous chunk's last sample.

    Notes
    -----
    The file is checked when this is called (format, header, columns, truncated last line); the
    data rows when the chunks are read.  Units are settled on the first :data:`RATE_STEPS`
    samples, as :func:`read_recording` does (the same result).  CSV is read with pandas ``chunksize``, Parquet by pyarrow batches, HDF5 by
    slicing; npz (coahrs' and skdh's) and CWA are loaded whole and sliced.
    """
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, (int, np.integer)) or chunk_samples < 1:
        raise ValueError(f"chunk_samples must be a positive integer; got {chunk_samples!r}")
    opts = reading_options(rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times, sensor)
    src = open_source(path, format, opts)
    reader = Assembler(src, opts)
    return reader.iterate(int(chunk_samples), warn_prefix=True)


def read_broad(path) -> Recording:
    """Read one trial of the BROAD benchmark (Laidig et al. 2021, CC-BY-4.0) from its HDF5 file.

    ``imu_gyr`` (rad/s), ``imu_acc`` (m/s²), ``imu_mag`` (µT), ``opt_quat`` (ENU) as
    ``reference``, ``movement`` as ``mask``, the ``sampling_rate`` attribute as ``rate_hz``;
    other per-sample datasets (``opt_pos``) go to ``extra`` (``opt_pos_x``, ...).  Errors are
    :class:`RecordingError`.
    """
    return read_recording(path, format="broad")


def read_npz(path) -> Recording:
    """Read a recording written by :func:`write_npz` / :func:`write_recording`."""
    return read_recording(path, format="npz")


def example_recording() -> Recording:
    """The excerpt of BROAD trial 07 shipped with coahrs (see the README for its attribution)."""
    with resources.as_file(resources.files("coahrs") / "data" / "broad_07_excerpt.npz") as p:
        rec = read_npz(p)
    rec.units["mag"] = "uT"
    return rec
