"""Recordings in, orientations out: the data structure, the readers and the writers.

A :class:`Recording` holds gyroscope, accelerometer and magnetometer arrays in coahrs units
(rad/s, m/s² of specific force, any unit for the field), the nominal sampling rate, the time
stamps when the file has them, and optionally a reference attitude with the earth frame it is
expressed in and a mask of the samples that count for errors.

Reading
-------
:func:`read_recording` reads a whole file, :func:`iter_recording` the same data in consecutive
chunks without loading the file (concatenating the chunks gives exactly what
:func:`read_recording` returns).  Formats:

``csv``
    Generic CSV/TSV/whitespace text with one header line, columns found by their names
    (``gyr_x``/``Gyr_X``/``gyro_x``/``gx``/``wx``..., ``acc_x``/``ax``..., ``mag_x``/``mx``...,
    ``time``/``timestamp``/``t``..., ``quat_w..quat_z``/``q0..q3``/``qw..qz``); a unit suffix in
    the name (``gyr_x_deg_s``, ``acc_x_g``, ``gyr_x [deg/s]``, ``time_ms``) or a row of units
    under the header sets the unit.  Vendors' layouts read as they are exported: Shimmer
    Consensys (``"sep=<tab>"``, ``<Device>_Gyro_X_CAL``, ``_Accel_LN_``/``_Accel_WR_``,
    ``_Mag_X_CAL``, ``_Timestamp_Unix_CAL`` in ms, rows of formats and units), EuRoC/ASL
    ``imu0/data.csv`` (``#timestamp [ns],w_RS_S_x [rad s^-1],...,a_RS_S_x [m s^-2],...``),
    biologging tags (CATS: ``Date (UTC)``, ``Time (UTC)``, ``Gyroscope X [mrad/s]``, Latin-1),
    x-io NGIMU ``sensors.csv`` and x-IMU3 ``Inertial.csv`` (``Gyroscope X (deg/s)``,
    ``Accelerometer X (g)``, ``Timestamp (us)``),
    data loggers (``%`` comment lines), ISO-8601 time stamps; a log of numbers without column
    names reads with the columns given by position, counted from 0 (``columns={"gyr_x": 1,
    ...}``, CLI ``--column gyr_x=1``); see :func:`read_recording`.
``xsens``
    MT Manager text/CSV exports: a block of ``//`` header lines (``// Update Rate: 100.0Hz``,
    ``// Coordinate system: ENU``...), then ``PacketCounter  SampleTimeFine  Acc_X ... Quat_q3``.
``xsens_dot``
    Xsens DOT (Movella DOT app and SDK) CSV exports: ``sep=,``, lines of device information
    (``DeviceTag:,bei``, ``OutputRate:,60Hz``, ``DOT Identifier:``...), then
    ``PacketCounter,SampleTimeFine,Quat_W..Z`` or ``Euler_X..Z``, ``Acc_X..``, ``Gyr_X..``,
    ``Mag_X..``: SampleTimeFine in µs, Gyr in deg/s; delta quantities (``dq_W..Z``,
    ``dv[1]..[3]``) are read as rates over the sample period.  Without the information lines it
    is told from an MT Manager export by its columns and the step of SampleTimeFine, or refused
    where nothing tells them apart (:func:`coahrs.io.xsens.flavour`).
``mind_monitor``
    Mind Monitor (Muse headband) exports: ``TimeStamp``, EEG columns, ``Accelerometer_X`` (g),
    ``Gyro_X`` (deg/s), ``Elements`` markers.
``broad``
    One trial of the BROAD benchmark (HDF5).
``apdm``
    APDM Opal recordings exported as HDF5 by Mobility Lab / Moveo (format versions 5 and 4):
    ``/Sensors/<ID>/Gyroscope`` (rad/s), ``Accelerometer`` (m/s²), ``Magnetometer`` (µT), ``Time``
    (µs), ``Configuration`` attributes ``Label 0`` and ``Sample Rate``; one sensor at a time, named
    by ``sensor=`` (label or ID) where the file has several.
``cwa``
    Axivity AX6 ``.cwa`` files (Open Movement), through the optional package ``cwa-reader-rs``
    (``pip install 'coahrs[cwa]'``); an AX3 (no gyroscope) is refused, saying so.
``parquet``, ``npz``
    Written by :func:`write_recording` (lossless); Parquet files from elsewhere are read with the
    same column detection as CSV.
``skdh``
    ``.npz`` files of scikit-digital-health's data dictionary (``accel`` in g, ``gyro`` in rad/s,
    ``time`` in s, ``fs``).

A recording of **one file per sensor** (phyphox, Sensor Logger, MbientLab MetaWear, x-IMU3: a
folder, a zip archive of the export or a list of files) is read by :func:`read_session`: the
files are told apart by their columns and names, and the accelerometer and magnetometer are
interpolated linearly at the gyroscope's time stamps (:mod:`coahrs.io.timebase`; samples outside
the span all files cover are dropped with a :class:`SpanWarning`); then the units of the files
are checked as those of one file are (below), each problem naming the file of that sensor, and
``gyr_unit``/``acc_unit`` apply to the gyroscope's and the accelerometer's file.
:func:`inspect_session` shows the files, the sensor each holds, their rates, the common time
base and the units with their evidence.

Every problem with a file raises :class:`RecordingError`, whose message starts with the place:
``"{path}:{line}:{column}: {problem}"`` (line 1-based as in a text editor, header lines counted;
line and column only where known).  The sensors' units are checked by physics
(:mod:`coahrs.io.units`: the accelerometer norm at rest, gravity turning as the gyroscope says):
a unit declared by the file that the data contradict is a :class:`RecordingError` with the
evidence, an undeclared one is inferred where the data are clear and is a :class:`RecordingError`
naming the option (``gyr_unit``, ``acc_unit``) where they are not (too short, too still: no
default unit is taken silently), and an explicit option that the data contradict gives a
:class:`UnitWarning`; ``Recording.unit_evidence`` says which unit came from where, and
:func:`inspect_recording` shows it all before anything runs.  Where an option of
:func:`read_recording` is the fix, both carry it as ``option = (keyword, example)`` (e.g.
``("columns", "gyr_x=NAME")``); ``str()`` ends with it in Python spelling (``...; pass
columns={'gyr_x': ...}``) and ``message(spell)`` spells it otherwise (a CLI: ``...; pass
--column gyr_x=NAME``).  A folder or a missing file is a :class:`RecordingError` saying so,
whatever its name.

An empty or ``NaN`` cell of a sensor column is a missing value: NaN in the arrays, a sample the
observer skips (flags ``NO_ACC``, ``NO_MAG``, ``BAD_GYR``); in a quaternion column, a NaN row of
``reference``.  ``inf`` (and a number past the float64 range) reads as infinite, which the observer
treats alike.  Time stamps that repeat or go back follow the ``repeated_times`` option of
:func:`read_recording` (by default a handful, at most 0.1 % of the rows, are dropped with a
:class:`TimeStampWarning`).  Anything else is a :class:`RecordingError`: text in a number column,
a time stamp that is missing or not finite (or repeated or going back beyond the policy), a row with fewer fields than the columns in use or
with more than the header (beyond empty ones: a trailing delimiter), a rate in the file that is
not a positive number, arrays of the wrong shape or dtype in a binary file, a damaged file.

Writing
-------
:func:`write_recording` (``.npz``, ``.parquet``), :func:`write_orientation` and the chunked
:class:`OrientationWriter` (``.csv``, ``.parquet``, ``.h5``/``.hdf5``; columns ``time_s, q_w,
q_x, q_y, q_z, roll_deg, pitch_deg, yaw_deg`` and optional error columns), read back with
:func:`read_orientation`.  A CSV file starts with its header row (``pandas.read_csv`` reads it
as is); its frame and rate are in the sidecar ``out.csv.json`` next to it, those of Parquet and
HDF5 files in the file's own metadata (:mod:`coahrs.io.orientation`).  Every writer writes a
temporary file in the target's folder and renames it into place, so a crash never leaves a
half-written file.

Package layout
--------------
One module per concept; the names above are re-exported here.

======================  =======================================================================
``recording``           :class:`Recording`, :data:`GAP_FACTOR`
``errors``              :class:`RecordingError`, :class:`UnitWarning`, message helpers
``columns``             column names → roles and units (:func:`coahrs.io.columns.detect`)
``clock``               time columns checked and converted to seconds
``timestamps``          time stamps written as text (ISO 8601, date and time-of-day columns)
``preamble``            the lines around a text header: comments, ``sep=``, ``#`` header, unit rows
``text``                generic CSV/TSV/whitespace text (format ``csv``)
``xsens``               Xsens MT Manager exports, a flavour of ``text`` (format ``xsens``), and
                        which Xsens exporter wrote a file
``xsens_dot``           Xsens DOT exports, a flavour of ``xsens`` (format ``xsens_dot``)
``mind_monitor``        Mind Monitor (Muse) exports, a flavour of ``text`` (format ``mind_monitor``)
``broad``               BROAD HDF5 trials (format ``broad``)
``apdm``                APDM Opal HDF5 exports (format ``apdm``)
``cwa``                 Axivity CWA files, through ``cwa-reader-rs`` (format ``cwa``)
``parquet``             Parquet files (format ``parquet``)
``npz``                 coahrs ``.npz`` files (format ``npz``)
``skdh_npz``            scikit-digital-health ``.npz`` files (format ``skdh``)
``registry``            the formats, and how ``format="auto"`` picks one
``repeats``             the ``repeated_times`` policy for time stamps that repeat or go back
``units``               the sensors' units told by physics (gravity turning against the gyroscope)
``unit_policy``         declared, optional and inferred units weighed against that evidence
``assembly``            raw chunks → Recording chunks (units settled, rate, gaps)
``reading``             :func:`read_recording`, :func:`iter_recording` and the shortcuts
``inspection``          :func:`inspect_recording`, :func:`inspect_session`: what would be read
``recording_writer``    :func:`write_recording`, :func:`write_npz`
``sensor_file``         one file of one sensor (phyphox, Sensor Logger, MetaWear, x-IMU3 layouts)
``timebase``            several streams on one time base (:func:`coahrs.io.timebase.align`)
``session``             :func:`read_session`: a recording of per-sensor files
``orientation``         the orientation file layout (:data:`ORIENTATION_COLUMNS`)
``orientation_writer``  :class:`OrientationWriter`, :func:`write_orientation`
``orientation_reader``  :func:`read_orientation`
======================  =======================================================================

Module constants (:data:`RATE_STEPS` of ``assembly``, ``WRITE_CHUNK`` of
``orientation_writer``) are looked up in their own module: set them there, not here.

Adding a format
---------------
Write one module, e.g. ``coahrs/io/myformat.py``, with ``NAME = "myformat"`` (the value of
``format=`` and of the CLI's ``--format``), ``SUFFIXES = (".myf",)`` (the suffixes
``format="auto"`` gives it) and ``open_source(path, opts)``, which returns a source whose
``chunks()`` yields raw chunks in the file's units (the source's attributes are listed in
:mod:`coahrs.io.registry`, a raw chunk in :mod:`coahrs.io.assembly`; tables with named columns
use :func:`coahrs.io.columns.detect`; units, time stamps, rate and gaps are done by the
assembly).  A format that shares its suffixes with another also has ``claims(path) -> bool``.
Then add the module to :data:`coahrs.io.registry.FORMATS`: one line.
"""

from .assembly import RATE_STEPS
from .columns import ROLES
from .errors import RecordingError, TimeStampWarning, UnitWarning
from .inspection import Inspection, inspect_recording, inspect_session
from .orientation import ORIENTATION_COLUMNS
from .orientation_reader import read_orientation
from .orientation_writer import OrientationWriter, write_orientation
from .reading import example_recording, iter_recording, read_broad, read_npz, read_recording
from .recording import GAP_FACTOR, Recording
from .recording_writer import write_npz, write_recording
from .session import read_session
from .timebase import SpanWarning

__all__ = [
    "Recording",
    "RecordingError",
    "UnitWarning",
    "TimeStampWarning",
    "SpanWarning",
    "read_recording",
    "iter_recording",
    "inspect_recording",
    "Inspection",
    "read_session",
    "inspect_session",
    "write_recording",
    "write_orientation",
    "OrientationWriter",
    "read_orientation",
    "ORIENTATION_COLUMNS",
    "ROLES",
    "read_broad",
    "read_npz",
    "write_npz",
    "example_recording",
]
