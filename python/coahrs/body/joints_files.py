"""Joint angles from files to a file: a session's files matched to a model's sensors
(:func:`read_model_session`), the joints file (:func:`write_joints_csv`), its summary
and its summary (:func:`joints_summary`); the whole of ``coahrs joints`` in one call is
:func:`coahrs.joints_pipeline.run_joints`.

The files of a session, for a model whose sensors are ``thigh_imu`` and ``shank_imu``:

- one file per sensor, each named by its sensor (``thigh_imu.csv``, ``shank_imu.csv``: the file
  stem is the sensor name), or named explicitly (``sensor_files={"thigh_imu": "a.csv"}``);
- a folder holding such files (other files in it are ignored);
- one text file whose columns carry a prefix per sensor (``thigh_imu_gyr_x, ...``, see
  :func:`coahrs.body.read_sensors`).

The joints file is CSV: ``time_s``, then ``<joint>_<angle>_deg`` for every angle of every joint
in model order (and, on request, ``<segment>_qw`` … ``_qz`` of every segment), written to a
temporary file renamed into place: a run that fails leaves no file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Dict

import numpy as np

from ..files import AtomicPath
from ..io.errors import RecordingError
from ..joint_heading import FLAG_AXES_ESTIMATED
from .joints import JointsResult
from .model import BodyModel
from .session import Session, read_sensors, sensor_prefixes

__all__ = ["read_model_session", "write_joints_csv", "read_joints_csv", "joints_summary"]


def _by_stem(files, sensors) -> Dict[str, Path]:
    out: Dict[str, Path] = {}
    for f in files:
        stem = Path(f).stem
        if stem in sensors:
            if stem in out:
                raise RecordingError(f, f"{out[stem]} and {f} are both files of sensor {stem!r}; give one")
            out[stem] = Path(f)
    return out


def read_model_session(model: BodyModel, inputs, *, sensor_files=None, clock="shared", missing="refuse",
                       **read_options) -> Session:
    """The session of ``model``'s sensors from its files (see the module for the layouts).

    Parameters
    ----------
    model : BodyModel
    inputs : path or list of paths
        Files named by their sensors, a folder of them, or one file of prefixed columns; may be
        empty when ``sensor_files`` names every sensor.
    sensor_files : dict of str → path, optional
        Sensor name → its file, for files not named by their sensor.
    clock, missing, **read_options
        As for :func:`coahrs.body.read_sensors`.

    Raises
    ------
    RecordingError
        A file or folder that cannot be read, a file that matches no sensor, a sensor without a
        file (each naming the file or the sensor and what to give).
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    inputs = [Path(p) for p in (inputs or [])]
    sensors = list(model.sensors)
    given = dict(sensor_files or {})
    unknown = [k for k in given if k not in sensors]
    if unknown:
        raise ValueError(f"sensor_files names {unknown[0]!r}, not a sensor of the model (sensors: {', '.join(sensors)})")
    for k, p in given.items():
        if not Path(p).is_file():
            raise RecordingError(p, f"no such file (the file of sensor {k!r})")
    for p in inputs:
        if not p.exists():
            raise RecordingError(p, "no such file or folder")
    if len(inputs) == 1 and inputs[0].is_dir():
        folder = inputs[0]
        entries = sorted(f for f in folder.iterdir() if f.is_file() and not f.name.startswith("."))
        found = _by_stem(entries, sensors)
        if found or given or len(entries) != 1:
            return _read_files(sensors, {**found, **given}, folder, "in the folder", clock, missing, read_options)
        inputs = entries                     # a folder of one file: a file of prefixed columns
    if len(inputs) == 1 and not given and inputs[0].stem not in sensors:
        path = inputs[0]
        found = sensor_prefixes(path)
        lacking = [s for s in sensors if s not in found]
        if lacking:
            raise RecordingError(path, f"neither named by a sensor of the model ({', '.join(sensors)}) nor holding "
                                       f"every sensor's columns (no columns {lacking[0]}_gyr_x, ...); give one file "
                                       f"per sensor, named by it or named so",
                                 option=("sensor_files", f"{lacking[0]}=FILE"))
        return read_sensors(path, sensors=sensors, clock=clock, missing=missing, **read_options)
    for p in inputs:
        if p.is_dir():
            raise RecordingError(p, "is a folder: give one folder alone, or files")
    stray = [p for p in inputs if p.stem not in sensors]
    if stray:
        raise RecordingError(stray[0], f"its name matches no sensor of the model ({', '.join(sensors)}); name the "
                                       f"file by its sensor, or say whose it is",
                             option=("sensor_files", f"{sensors[0]}={stray[0]}"))
    return _read_files(sensors, {**_by_stem(inputs, sensors), **given}, None, "among the inputs", clock, missing,
                       read_options)


def _read_files(sensors, files, folder, where, clock, missing, read_options) -> Session:
    """The session of ``files`` (sensor → path), or a RecordingError naming the sensors without one."""
    lacking = [s for s in sensors if s not in files]
    if lacking:
        problem = (f"no file of sensor{'s' if len(lacking) > 1 else ''} {', '.join(map(repr, lacking))} {where} "
                   f"(looked for files named {lacking[0]}.*); name each file by its sensor, or give its file")
        option = ("sensor_files", f"{lacking[0]}=FILE")
        raise RecordingError(folder, problem, option=option) if folder else RecordingError(problem, option=option)
    return read_sensors({s: Path(files[s]) for s in sensors}, clock=clock, missing=missing, **read_options)


def write_joints_csv(result: JointsResult, path, *, segments: bool = False) -> Path:
    """Write ``result`` as a joints CSV file (see the module), atomically; returns the path."""
    table = result.columns(segments=segments)
    names = list(table)
    data = np.column_stack([np.asarray(table[n], dtype=float) for n in names])
    path = Path(path)
    with AtomicPath(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(names) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.10g")
    return path


def _figures(quality) -> str:
    return ", ".join(f"{k} {v:.3g}" for k, v in quality.items() if k != "samples_used")


def joints_summary(result: JointsResult) -> str:
    """A paragraph: the session, every angle's range of motion, every segment's calibration and its
    quality figures."""
    n = len(result)
    span = float(result.t_s[-1] - result.t_s[0]) if n > 1 else 0.0
    lines = [f"{result.model.name or 'body model'}: {n} samples over {span:.2f} s, "
             f"{len(result.model.joints)} joint{'s' if len(result.model.joints) != 1 else ''}",
             "range of motion (deg):"]
    rom = result.range_of_motion
    for joint, angles in rom.items():
        for angle, r in angles.items():
            lines.append(f"  {joint} {angle}: {r['min_deg']:.1f} to {r['max_deg']:.1f} (range {r['range_deg']:.1f})")
    lines.append("calibration:")
    for segment, a in result.alignments.items():
        free = "" if a.free_axis is None else f", free about {np.round(a.free_axis, 3).tolist()}"
        figures = _figures(a.quality)
        lines.append(f"  {segment} ({a.sensor}): {a.method}{free}{'; ' + figures if figures else ''}")
    if result.constraints:
        lines.append("heading through the joints:")
        mismatch = result.mismatch_fraction()
        for j in result.model.joints:
            c = result.constraints.get(j.name)
            if c is None:
                lines.append(f"  {j.name} ({j.type}): none, the child's heading as its sensor has it")
                continue
            axes = ""
            off = result.joint_offsets.get(j.name)
            if c.get("estimate_axes") and off is not None:
                used = float(np.mean((np.asarray(off.flags) & FLAG_AXES_ESTIMATED) != 0))
                axes = f"; its axes estimated on the fly, in use on {100 * used:.1f}% of the samples"
            lines.append(f"  {j.name} ({j.type}): the child's heading held to the parent's; constraint residual above "
                         f"its limit on {100 * mismatch.get(j.name, 0.0):.1f}% of the samples{axes}")
    return "\n".join(lines)


def read_joints_csv(path) -> Dict[str, np.ndarray]:
    """The columns of a joints CSV file by name (for checking one written by
    :func:`write_joints_csv`)."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise RecordingError(path, f"not a joints file: {exc}") from None
    return {n: data[:, k] for k, n in enumerate(names)}

