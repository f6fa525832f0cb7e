"""The ``coahrs`` command: recordings in, orientations out.

A thin layer over the Python API: the options parsed here become the option dataclasses of
:mod:`coahrs.pipeline` (:class:`~coahrs.pipeline.ReadOptions`,
:class:`~coahrs.pipeline.EstimationOptions`, :class:`~coahrs.pipeline.OutputOptions`), the
commands call the pipeline (and :mod:`coahrs.tuning`, :mod:`coahrs.batch`, :mod:`coahrs.plotting`,
:mod:`coahrs.report`, :mod:`coahrs.calibration`) and print what they return::

    coahrs run RECORDING -o ORIENTATION     estimate, write time/quaternion/Euler (and errors)
    coahrs eval ESTIMATE [--reference REF]  BROAD errors, Euler and quaternion errors, convergence
    coahrs plot INPUT [-o OUTDIR]           figures (quaternions, Euler angles, errors, sensors)
    coahrs report INPUT -o REPORT.html      one self-contained HTML report
    coahrs bode [--set NAME=VALUE ...]      crossover frequencies and Bode plot of F1, F2
    coahrs demo [-o OUTDIR]                 the whole job on the example recording shipped with coahrs
    coahrs calibrate-mag INPUT -o CAL.json  magnetometer hard-/soft-iron calibration (ellipsoid fit)
    coahrs tune DATA... -o PARAMS.json      fit the parameters to recordings with a reference
    coahrs batch INPUT... -o OUTDIR         coahrs run on many recordings, in parallel on Dask
    coahrs joints MODEL INPUT... -o FILE    joint angles of a body model's session of sensors

Exit status: 0 success, 1 failed input (unreadable or malformed file, data the library rejects;
for ``batch``: any file failed), 2 usage error (bad options, parameter names or values); see
:func:`coahrs.errors.classify`. Errors print one line ``coahrs: error: ...`` on stderr, naming
the command-line options (:func:`spell_option`); ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import textwrap
import traceback
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import EXIT_INPUT, EXIT_OK, EXIT_USAGE, InputError, UsageError, classify, message_of, one_line
from .files import json_safe, same_file
from .pipeline import (
    DEFAULT_CHUNK_SAMPLES,
    EXTRA_OUTPUTS,
    INPUT_FORMATS,
    EstimationOptions,
    OutputOptions,
    ReadOptions,
    evaluate_estimate,
    iter_input,
    load_estimate,
    require_file,
    run_file,
)

__all__ = ["main", "build_parser", "spell_option"]

PROG = "coahrs"
FRAME_CHOICES = ("NED", "ENU")
#: Default of ``--chunk-samples`` (read when the parser is built).
DEFAULT_CHUNK = DEFAULT_CHUNK_SAMPLES

#: Python keyword (of :func:`coahrs.io.read_recording` or a field of the pipeline's option
#: dataclasses) -> (command-line option, its metavar): how the messages name an option here.
CLI_OPTIONS = {
    "format": ("--format", "FORMAT"),
    "columns": ("--column", "ROLE=NAME"),
    "rate_hz": ("--rate", "HZ"),
    "time_unit": ("--time-unit", "UNIT"),
    "repeated_times": ("--repeated-times", "POLICY"),
    "sensor": ("--sensor", "LABEL"),
    "gyr_unit": ("--gyr-unit", "UNIT"),
    "acc_unit": ("--acc-unit", "UNIT"),
    "variant": ("--variant", "NAME"),
    "frame": ("--frame", "FRAME"),
    "params": ("--params", "FILE.json"),
    "initial_quat": ("--initial-quat", "W,X,Y,Z"),
    "initial_gyr_bias_dps": ("--initial-gyr-bias", "X,Y,Z"),
    "use_mag": ("--no-mag", None),
    "mag_calibration": ("--mag-calibration", "CAL.json"),
    "chunk_samples": ("--chunk-samples", "N"),
    "extra": ("--outputs", "NAME,..."),
    "reference": ("--reference", "REF"),
    "output": ("-o", "OUTPUT"),
    "output_dir": ("-o", "OUTDIR"),
    "output_format": ("--output-format", "FORMAT"),
    "scheduler": ("--scheduler", "tcp://HOST:PORT"),
    "sensor_files": ("--sensor", "NAME=FILE"),
    "calibration": ("--calibration", "CHOICE"),
    "static_window_s": ("--static-window", "START:END"),
    "mountings": ("--mounting", "SEGMENT=W,X,Y,Z"),
    "pose": ("--pose", "NAME"),
    "forward": ("--forward", "X,Y,Z"),
    "model": ("--model", "MODEL"),
}


def spell_option(keyword: str, example=None) -> str:
    """How the command line names the option ``keyword`` (a Python keyword), with ``example``
    (a value, or None for the option's metavar): ``("columns", "gyr_x=NAME")`` -> ``"--column
    gyr_x=NAME"``, ``("rate_hz", None)`` -> ``"--rate HZ"``. The ``spell`` of
    :func:`coahrs.errors.classify` and of ``message(spell)`` of :class:`coahrs.io.RecordingError`."""
    flag, metavar = CLI_OPTIONS.get(keyword, ("--" + str(keyword).replace("_", "-"), None))
    if example is None or example == "":
        return flag if metavar is None else f"{flag} {metavar}"
    if isinstance(example, dict):
        text = " ".join(f"{flag} {k}={v}" for k, v in example.items())
        return text or flag
    if isinstance(example, (list, tuple)):
        example = ",".join(str(v) for v in example)
    return f"{flag} {example}"


# ------------------------------------------------------------------------------------------------
# Small helpers
# ------------------------------------------------------------------------------------------------


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _bar(desc, unit="sample", total=None):
    """A tqdm progress bar on stderr, drawn only on a terminal and only after the first second."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr,
                disable=not _stderr_is_tty(), delay=1.0, leave=False, dynamic_ncols=True)


# ------------------------------------------------------------------------------------------------
# Options: argparse -> the pipeline's option dataclasses
# ------------------------------------------------------------------------------------------------


def _load_params(args) -> dict:
    """``--params FILE.json`` overridden by ``--set NAME=VALUE`` (values parsed as JSON)."""
    return _params_and_variant(args)[1]


def _params_and_variant(args):
    """``(variant named by the --params file or None, parameters)``: the file (a plain JSON object
    or a parameter file of ``coahrs tune``) overridden by ``--set NAME=VALUE``."""
    from .tuning import ParamsFileError, load_params

    variant, params = None, {}
    if getattr(args, "params", None):
        path = Path(args.params)
        try:
            variant, data = load_params(path)
        except FileNotFoundError:
            raise InputError(f"{path}: no such file (--params)") from None
        except ParamsFileError as exc:
            raise (InputError if exc.syntax else UsageError)(str(exc)) from None
        except OSError as exc:
            raise InputError(f"{path}: cannot read the parameter file: {exc}") from exc
        params.update(data)
    for item in getattr(args, "set", None) or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--set {item!r}: expected NAME=VALUE, e.g. --set k_lin=0.5")
        try:
            params[name] = json.loads(value)
        except json.JSONDecodeError:
            raise UsageError(f"--set {item}: the value must be a JSON number, list or null "
                             f"(e.g. 0.5, [0.5,0.5,1], null)") from None
    return variant, params


def _parse_numbers(text, option, n, what):
    """``n`` numbers of an option written ``A,B,...`` (commas or spaces), or None when not given."""
    if text is None:
        return None
    parts = [p for p in text.replace(" ", ",").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n:
        raise UsageError(f"{option} {text!r}: expected {what}")
    return values


def _parse_bias(text):
    return _parse_numbers(text, "--initial-gyr-bias", 3, "three numbers X,Y,Z (deg/s, the sensor's axes)")


def _parse_quat(text):
    return _parse_numbers(text, "--initial-quat", 4, "four numbers W,X,Y,Z")


def _resolve_variant(args, file_variant) -> str:
    """``--variant``, else the variant the --params file names, else "extended"."""
    variant = getattr(args, "variant", None)
    if variant and file_variant and variant != file_variant:
        warnings.warn(f"{args.params} holds parameters of variant {file_variant!r}; running --variant {variant}",
                      UserWarning)
    return variant or file_variant or "extended"


def _model_inclination(args) -> dict:
    """``{"mag_inclination_deg": ...}`` from ``--mag-location``/``--mag-date`` (IGRF), or ``{}``."""
    location = getattr(args, "mag_location", None)
    date = getattr(args, "mag_date", None)
    if location is None and date is None:
        return {}
    if location is None or date is None:
        raise UsageError("--mag-location and --mag-date go together (the model field depends on both)")
    try:
        parts = [float(v) for v in location.split(",")]
    except ValueError:
        parts = []
    if len(parts) not in (2, 3):
        raise UsageError(f"--mag-location {location!r}: expected LAT,LON or LAT,LON,ALT_KM in degrees and km")
    from .magnetic import geomagnetic_field

    try:
        field = geomagnetic_field(parts[0], parts[1], date, altitude_km=parts[2] if len(parts) == 3 else 0.0)
    except ImportError as exc:
        raise UsageError(f"--mag-location needs the ppigrf package (pip install ppigrf): {exc}") from None
    except ValueError as exc:
        raise UsageError(f"--mag-location/--mag-date: {one_line(exc)}") from None
    return {"mag_inclination_deg": field.inclination_deg}


def _mag_calibration(args):
    """The calibration of ``--mag-calibration CAL.json``, or None; a bad file is an input error
    (a CalibrationError, "CAL.json: problem")."""
    path = getattr(args, "mag_calibration", None)
    if not path:
        return None
    from .calibration import load_mag_calibration

    if getattr(args, "no_mag", False):
        warnings.warn("--no-mag: the magnetometer is not used, so --mag-calibration has no effect", UserWarning)
    return load_mag_calibration(path)


def _estimation(args) -> EstimationOptions:
    """The estimation options (a ValueError of the library about them is a usage error)."""
    file_variant, params = _params_and_variant(args)
    variant = _resolve_variant(args, file_variant)
    params.update(_model_inclination(args))
    return EstimationOptions(variant=variant, frame=getattr(args, "frame", None), params=params,
                             initial_quat=_parse_quat(getattr(args, "initial_quat", None)),
                             initial_gyr_bias_dps=_parse_bias(getattr(args, "initial_gyr_bias", None)),
                             use_mag=not getattr(args, "no_mag", False), mag_calibration=_mag_calibration(args),
                             chunk_samples=getattr(args, "chunk_samples", None) or DEFAULT_CHUNK)


def _reading(args) -> ReadOptions:
    """The reading options (``--format``, ``--rate``, the units, ``--column ROLE=NAME``)."""
    columns = {}
    for item in getattr(args, "column", None) or []:
        role, sep, name = item.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise UsageError(f"--column {item!r}: expected ROLE=NAME, e.g. --column gyr_x=GyroX")
        name = name.strip()
        # digits: the column's position, counted from 0 (a file without column names has no names)
        columns[role.strip()] = int(name) if name.isascii() and name.isdigit() else name
    return ReadOptions(format=getattr(args, "format", "auto") or "auto", rate_hz=getattr(args, "rate", None),
                       gyr_unit=getattr(args, "gyr_unit", None), acc_unit=getattr(args, "acc_unit", None),
                       time_unit=getattr(args, "time_unit", None), columns=columns or None,
                       repeated_times=getattr(args, "repeated_times", None), sensor=getattr(args, "sensor", None))


def _outputs(args) -> OutputOptions:
    """``--outputs NAME,...``."""
    return OutputOptions(extra=tuple(n.strip() for n in (getattr(args, "outputs", None) or "").split(",") if n.strip()))


# ------------------------------------------------------------------------------------------------
# Subcommands
# ------------------------------------------------------------------------------------------------


def cmd_run(args) -> int:
    estimation, reading, outputs = _estimation(args), _reading(args), _outputs(args)
    inputs = args.input
    if len(inputs) == 1 and not os.path.isdir(inputs[0]) and Path(inputs[0]).suffix.lower() != ".zip":
        source, reading_of_file = inputs[0], reading
    else:
        source, reading_of_file = _session(inputs, args, reading), None
    result = run_file(source, args.output, reading=reading_of_file, estimation=estimation, outputs=outputs,
                      progress=_stderr_is_tty())
    if result.reading:
        print(result.reading)
    print(result.text)
    return EXIT_OK


def cmd_inspect(args) -> int:
    from .io import inspect_recording, inspect_session
    from .io.session import is_session

    reading = _reading(args)
    if is_session(args.inputs):
        _refuse_per_file_options(reading)
        inputs = args.inputs
        found = [inspect_session(inputs[0] if len(inputs) == 1 else inputs, rate_hz=reading.rate_hz,
                                 gyr_unit=reading.gyr_unit, acc_unit=reading.acc_unit,
                                 repeated_times=reading.repeated_times)]
    else:
        kwargs = reading.reader_kwargs()
        found = [inspect_recording(path, **kwargs) for path in args.inputs]
    if args.json:
        print(json.dumps(json_safe([f.to_dict() for f in found]), allow_nan=False))
    else:
        print("\n".join(f.text(spell_option) for f in found))
    return EXIT_INPUT if any(f.problems for f in found) else EXIT_OK


def _session(inputs, args, reading):
    """The recording of per-sensor files (several INPUTs, or a folder): :func:`coahrs.io.read_session`."""
    from .io import read_session

    _refuse_per_file_options(reading)
    for path in inputs:
        if same_file(path, args.output):
            raise UsageError("{option}: the output would replace an input", option=("output", str(args.output)))
    return read_session(inputs[0] if len(inputs) == 1 else inputs, rate_hz=reading.rate_hz,
                        gyr_unit=reading.gyr_unit, acc_unit=reading.acc_unit, repeated_times=reading.repeated_times)


def _refuse_per_file_options(reading):
    """UsageError for the reading options that a session's files do not take (``--gyr-unit`` and
    ``--acc-unit`` apply to the gyroscope's and the accelerometer's file)."""
    per_file = [("--format", reading.format != "auto"), ("--time-unit", reading.time_unit),
                ("--column", reading.columns), ("--sensor", reading.sensor)]
    given = [flag for flag, value in per_file if value]
    if given:
        raise UsageError(f"{', '.join(given)}: applies to one recording file; per-sensor files (several INPUTs or "
                         f"a folder) are told apart by their columns and names, each clock in its own unit")


def _estimate_of_input(path, args, *, need_reference: bool):
    estimation = _estimation(args)            # usage errors first
    return load_estimate(path, reading=_reading(args), estimation=estimation,
                         reference=getattr(args, "reference", None), need_reference=need_reference,
                         progress=_stderr_is_tty())


def cmd_eval(args) -> int:
    est = _estimate_of_input(args.estimate, args, need_reference=True)
    ev = evaluate_estimate(est, convergence_deg=args.convergence_deg)
    if args.json:
        out = {"estimate": str(args.estimate), "reference": est.reference_name, "frame": est.reference_frame}
        out.update(ev.as_dict())
        print(json.dumps(json_safe(out), allow_nan=False))
    else:
        src = str(args.estimate)
        against = est.reference_name if est.reference_name != src else "its reference"
        print(f"{src} against {against} ({est.reference_frame}; BROAD errors over the mask):")
        print(ev.format_table())
    return EXIT_OK


def _setup_matplotlib():
    os.environ.setdefault("MPLBACKEND", "Agg")


def cmd_plot(args) -> int:
    _setup_matplotlib()
    est = _estimate_of_input(args.input, args, need_reference=False)
    from . import plotting

    outdir = Path(args.output_dir)
    outdir.mkdir(parents=True, exist_ok=True)
    quat, frame = est.in_reference_frame()
    stem = Path(args.input).stem
    jobs = [("quaternions", lambda: plotting.plot_quaternions(est.t_s, quat, est.reference)),
            ("euler", lambda: plotting.plot_euler(est.t_s, quat, est.reference, frame=frame))]
    if est.recording is not None:
        jobs.append(("sensors", lambda: plotting.plot_sensors(est.recording)))
    written = []
    with _bar("figures", unit="figure", total=len(jobs)) as bar:
        for what, make in jobs:
            fig = make()
            path = outdir / f"{stem}-{what}.{args.image_format}"
            plotting.save_figure(fig, path)
            written.append(path)
            bar.update(1)
    for p in written:
        print(p)
    return EXIT_OK


def cmd_report(args) -> int:
    _setup_matplotlib()
    est = _estimate_of_input(args.input, args, need_reference=False)
    from .report import write_report

    ev = evaluate_estimate(est, convergence_deg=args.convergence_deg) if est.reference is not None else None
    quat, frame = est.in_reference_frame()
    title = args.title or f"coahrs — {est.name or Path(args.input).stem}"
    write_report(args.output, quat=quat, frame=frame, t_s=est.t_s, rate_hz=est.rate_hz,
                 reference=est.reference, rec=est.recording, evaluation=ev, title=title, max_frames=args.max_frames)
    if est.summary is not None:
        print(est.summary.text())
    if ev is not None:
        print(ev.format_table())
    print(f"wrote {args.output}")
    return EXIT_OK


def cmd_bode(args) -> int:
    import coahrs

    params = _load_params(args)
    inclination = args.inclination_deg
    if inclination is None:
        inclination = params.get("mag_inclination_deg")
    if inclination is None:
        inclination = 60.0
    with_mag = not args.no_mag
    try:
        coahrs.Observer(None, variant="paper", **params)     # the linearised loop is the paper's
        gains = coahrs.loop_gains(inclination_deg=float(inclination), with_mag=with_mag, **params)
    except (ValueError, TypeError) as exc:
        raise UsageError(one_line(exc)) from exc
    axes = ("heading", "tilt 1", "tilt 2")
    fc = [float(v) for v in gains.crossover_linear_hz]      # K = k_lin·G: the Bode plot's f_c
    fc_in = [float(v) for v in gains.crossover_hz]          # (k_sat/rho + k_lin)·G, inside the layer
    figure = None
    if args.output:
        if Path(args.output).suffix.lower() not in (".png", ".svg"):
            raise UsageError(f"-o {args.output}: the Bode plot is written as .png or .svg")
        _setup_matplotlib()
        from . import plotting

        fig = plotting.plot_bode(inclination_deg=float(inclination), with_mag=with_mag, **params)
        plotting.save_figure(fig, args.output)
        figure = str(args.output)
    if args.json:
        out = {"inclination_deg": float(inclination), "with_mag": with_mag, "axes": list(axes),
               "crossover_hz": fc, "crossover_inside_layer_hz": fc_in,
               "k_rad_s": [float(v) for v in gains.k_linear_rad_s],
               "k_inside_layer_rad_s": [float(v) for v in gains.k_rad_s],
               "max_switching_rate_rad_s": float(gains.max_switching_rate_rad_s), "figure": figure}
        print(json.dumps(json_safe(out), allow_nan=False))
        return EXIT_OK
    mag = "with magnetometer" if with_mag else "without magnetometer"
    print(f"Linearised observer (eqs. 18-21), magnetic inclination {float(inclination):g} deg, {mag}:")
    print("F1 = K/(s+K) low-pass on the LMA attitude, F2 = s/(s+K) high-pass on the integrated gyroscope,")
    print("crossover f_c = K/2pi per axis of the loop; K = k_lin*G, and (k_sat/rho + k_lin)*G inside the")
    print("boundary layer, where G is the fraction of an error one LMA step measures.")
    print(f"  {'axis':<8}  {'f_c (Hz)':>12}  {'f_c inside layer (Hz)':>22}")
    for name, a, b in zip(axes, fc, fc_in):
        print(f"  {name:<8}  {a:>12.6g}  {b:>22.6g}")
    print(f"Outside the boundary layer the switching term corrects at most "
          f"{gains.max_switching_rate_rad_s:.6g} rad/s per axis.")
    if figure:
        print(f"wrote {figure}")
    return EXIT_OK


def cmd_calibrate_mag(args) -> int:
    from . import io as cio
    from .calibration import fit_mag_calibration

    if Path(args.output).suffix.lower() != ".json":
        raise UsageError(f"-o {args.output}: the calibration is written as .json")
    reading = _reading(args)
    path = require_file(args.input)
    if same_file(path, args.output):
        raise UsageError(f"-o {args.output}: the output would replace the input")
    chunks = iter_input(path, reading, chunk_samples=DEFAULT_CHUNK)
    parts, unit = [], ""
    with _bar("read") as bar:
        for chunk in chunks:                  # only the magnetometer is kept: any file size
            if chunk.mag is None:
                raise InputError(f"{path}: the recording has no magnetometer columns")
            parts.append(np.asarray(chunk.mag, dtype=np.float64))
            unit = chunk.units.get("mag", "")
            bar.update(len(chunk))
    if not parts:
        raise InputError(f"{path}: the recording has no samples")
    try:
        cal = fit_mag_calibration(np.concatenate(parts), field_norm=args.field_norm,
                                  unit="" if unit == "unknown" else unit)
    except ValueError as exc:
        raise InputError(f"{path}: {one_line(exc)}") from exc
    cal.save(args.output)
    if args.json:
        print(json.dumps(json_safe(dict(input=str(path), output=str(args.output), **cal.as_dict())),
                         allow_nan=False))
    else:
        print(f"{path}: {cal.report()}")
        print(f"wrote {args.output}")
    return EXIT_OK


def cmd_demo(args) -> int:
    _setup_matplotlib()
    from . import io as cio
    from .report import write_report

    rec = cio.example_recording()
    outdir = Path(args.output_dir)
    outdir.mkdir(parents=True, exist_ok=True)
    estimation = EstimationOptions(frame="ENU")
    csv_path = outdir / "coahrs-demo-orientation.csv"
    html_path = outdir / "coahrs-demo-report.html"
    result = run_file(rec, csv_path, estimation=estimation, progress=_stderr_is_tty())
    # The report needs the estimate in memory: the 60-s excerpt is estimated again (a fraction of
    # a second), by the same engine, so the same bits as the file.
    est = load_estimate(rec, estimation=estimation)
    ev = evaluate_estimate(est, convergence_deg=5.0)
    write_report(html_path, quat=est.quat, frame=est.frame, t_s=est.t_s, rate_hz=rec.rate_hz,
                 reference=rec.reference, rec=rec, evaluation=ev,
                 title=f"coahrs demo — {rec.name} (BROAD excerpt)")
    print(replace(result.summary, source=f"example recording {rec.name}").text())
    print()
    print(f"Error against the optical reference ({est.reference_frame}; BROAD errors over the movement samples):")
    print(ev.format_table())
    print()
    print(f"wrote {csv_path}")
    print(f"wrote {html_path}")
    return EXIT_OK


def cmd_tune(args) -> int:
    import shlex

    from . import tuning

    file_variant, start = _params_and_variant(args)
    variant = _resolve_variant(args, file_variant)
    reading = _reading(args)
    folds = None if args.folds == "none" else args.folds
    groups = None
    if getattr(args, "groups", None) is not None:
        if folds != "groups":
            raise UsageError("--groups belongs to --folds groups")
        groups = [g.strip() for g in args.groups.split(",")]
        if len(groups) != len(args.data):
            raise UsageError(f"--groups {args.groups!r}: {len(groups)} labels for {len(args.data)} DATA; give one "
                             f"per recording, in order")
    elif folds == "groups":
        raise UsageError("--folds groups needs --groups LABEL,... (one per DATA)")
    space = None
    if args.tune:
        full = tuning.search_space(variant)
        names = [n.strip() for n in args.tune.split(",") if n.strip()]
        unknown = [n for n in names if n not in full]
        if unknown or not names:
            raise UsageError(f"--tune {args.tune!r}: choose from the search space of {variant}: {', '.join(full)}")
        space = {n: full[n] for n in names}
    try:
        tuning.validate(variant, space=space, start=start, objective=args.objective, folds=folds,
                        workers=args.workers, max_evals=args.max_evals)
    except ValueError as exc:
        raise UsageError(one_line(exc)) from exc
    if folds and len(args.data) < 2:
        raise UsageError(f"--folds {folds} needs at least 2 recordings; give more DATA or --folds none")
    paths = [str(require_file(p)) for p in args.data]
    if any(same_file(p, args.output) for p in paths):
        raise UsageError(f"-o {args.output}: the output would replace an input")
    with _bar("tune", unit="run") as bar:
        def progress(done, total):
            bar.total = total
            bar.update(done - bar.n)

        result = tuning.tune(paths, variant=variant, space=space, start=start, workers=args.workers,
                             max_evals=args.max_evals, scheduler=_scheduler(args),
                             folds=folds, groups=groups, objective=args.objective, progress=progress,
                             read_options=reading.reader_kwargs())
    command = shlex.join(str(a) for a in getattr(args, "command_line", None) or [PROG, "tune", *paths])
    tuning.save_params(args.output, result.params, variant=variant, provenance=result.provenance(command))
    print(tuning.format_summary(result))
    print(f"wrote {args.output}")
    return EXIT_OK


def _scheduler(args):
    """``--scheduler``, checked to need dask.distributed (a usage error without it), or None."""
    address = getattr(args, "scheduler", None)
    if not address:
        return None
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'dask[distributed]' "
                         "(or: pip install 'coahrs[batch]')") from None
    return address




def cmd_batch(args) -> int:
    from .batch import run_batch

    _scheduler(args)
    estimation, reading, outputs = _estimation(args), _reading(args), _outputs(args)
    joints = None
    if args.model:
        from .body import load_model

        joints = _calibration_options(args, load_model(args.model))
    elif args.calibration or args.static_window or args.forward or args.mounting:
        raise UsageError("--calibration, --static-window, --forward and --mounting go with --model MODEL")
    return run_batch(args.inputs, args.output_dir, reading=reading, estimation=estimation, outputs=outputs,
                     model=args.model, joints=joints,
                     output_format=args.output_format, workers=args.workers, scheduler=args.scheduler,
                     summary_json=args.summary_json, force=args.force, keep_tree=args.keep_tree,
                     command_line=getattr(args, "command_line", None), debug=bool(getattr(args, "debug", False)),
                     spell=spell_option)


def _pairs(items, option, what):
    """``NAME=VALUE`` options as a dict (a usage error naming ``option`` otherwise)."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"{option} {item!r}: expected {what}")
        out[name.strip()] = value.strip()
    return out


def _numbers(text, count, option):
    try:
        values = [float(v) for v in text.replace(":", ",").split(",")]
    except ValueError:
        values = []
    if len(values) != count:
        raise UsageError(f"{option} {text!r}: expected {count} numbers")
    return values


def _calibration_options(args, model) -> dict:
    """The calibration options of :func:`coahrs.body.estimate_joints` from the command line."""
    from .body import CALIBRATIONS, POSE_NAMES

    calibration, per_segment = "auto", {}
    for item in args.calibration or []:
        if "=" in item:
            per_segment.update(_pairs([item], "--calibration", "CHOICE or SEGMENT=CHOICE"))
        else:
            calibration = item
    for c in [calibration, *per_segment.values()]:
        if c not in CALIBRATIONS:
            raise UsageError(f"--calibration {c!r}: choose from {', '.join(CALIBRATIONS)}")
    if per_segment:
        calibration = {**{s.name: calibration for s in model.segments}, **per_segment}
    mountings = {k: _numbers(v, 4, f"--mounting {k}=") for k, v in _pairs(args.mounting, "--mounting",
                                                                           "SEGMENT=W,X,Y,Z").items()}
    if args.pose not in POSE_NAMES:
        raise UsageError(f"--pose {args.pose!r}: choose from {', '.join(POSE_NAMES)}")
    return dict(calibration=calibration, mountings=mountings or None, pose=args.pose, clock=args.clock,
                constraint=None if args.constraint == "none" else "auto",
                forward=None if args.forward is None else _numbers(args.forward, 3, "--forward"),
                static_window_s=None if args.static_window is None else _numbers(args.static_window, 2,
                                                                                  "--static-window"))


def cmd_joints(args) -> int:
    from .body import joints_summary, load_model
    from .joints_pipeline import run_joints

    model = load_model(args.model)
    sensor_files = _pairs(args.sensor_file, "--sensor", "NAME=FILE (a sensor of the model and its file)")
    read_options = {k: v for k, v in (("rate_hz", args.rate), ("gyr_unit", args.gyr_unit),
                                      ("acc_unit", args.acc_unit), ("time_unit", args.time_unit)) if v is not None}
    for target in (args.output, args.plot, args.report):
        if target and any(same_file(target, p) for p in [*args.inputs, *sensor_files.values(), args.model]):
            raise UsageError(f"{target}: is one of the inputs; write the output elsewhere")
    if args.plot and Path(args.plot).suffix.lower() not in (".png", ".svg"):
        raise UsageError(f"--plot {args.plot}: write a .png or .svg file")
    file_variant, params = _params_and_variant(args)
    result = run_joints(model, args.inputs, args.output, sensor_files=sensor_files, segments=args.segments,
                        plot=args.plot, report=args.report, read_options=read_options, variant=_resolve_variant(args, file_variant),
                        frame=args.frame or "NED", **_calibration_options(args, model), **params)
    print(joints_summary(result))
    for target in (args.output, args.plot, args.report):
        if target:
            print(f"wrote {target}")
    return EXIT_OK


# ------------------------------------------------------------------------------------------------
# The parser
# ------------------------------------------------------------------------------------------------

_MAIN_EPILOG = """\
examples:
  coahrs demo                                    the whole job on the example shipped with coahrs
  coahrs run trial.hdf5 -o orientation.csv       estimate; writes time, quaternion, roll/pitch/yaw
  coahrs run imu.csv --gyr-unit deg/s --acc-unit g --rate 100 -o out.parquet
  coahrs inspect imu.csv [--json]                what would be read: format, columns, units and why
  coahrs eval trial.hdf5                         errors against the recording's own reference
  coahrs eval orientation.csv --reference trial.hdf5 --json
  coahrs plot trial.hdf5 -o figures/             quaternion, Euler and sensor figures
  coahrs report trial.hdf5 -o report.html        estimate, errors, figures and a 3-D view in one file
  coahrs bode --set k_lin=0.5 -o bode.png        crossover frequencies and the Bode plot of F1, F2
  coahrs calibrate-mag tumble.csv -o cal.json    magnetometer calibration for run --mag-calibration
  coahrs tune trials/*.hdf5 -o tuned.json        fit the parameters; then: coahrs run X --params tuned.json
  coahrs batch trials/*.hdf5 -o out/             coahrs run on every file, in parallel (Dask), resumable

Run 'coahrs COMMAND --help' for the options of a command.
Exit status: 0 success, 1 failed input, 2 usage error. --debug shows the traceback of an error.
"""


def _param_epilog() -> str:
    from .observer import PARAM_DOC

    lines = ["parameters (--set NAME=VALUE, or the keys of a --params JSON file):"]
    for name, doc in PARAM_DOC.items():
        lines.append(f"  {name:<20} {doc.replace('None', 'null')}")
    return "\n".join(lines)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog):
        super().__init__(prog, max_help_position=30, width=min(100, _terminal_width()))


def _terminal_width() -> int:
    import shutil

    cols = shutil.get_terminal_size((100, 24)).columns
    return cols if cols >= 40 else 100


def _fill(text: str) -> str:
    """A description wrapped to the help width (the formatter keeps descriptions as written, so
    that the examples in the epilogs keep their layout)."""
    width = min(100, _terminal_width()) - 2
    return "\n\n".join(textwrap.fill(" ".join(par.split()), width) for par in text.split("\n\n"))


def _upper(value: str) -> str:
    return value.upper()


def _positive_int(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value!r}")
    return n


def _positive_float(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value!r}")
    return x


def _add_variant(group):
    from .observer import VARIANTS

    group.add_argument("--variant", choices=tuple(VARIANTS), default=None,
                       help="algorithm variant (default: the one the --params file names, else extended; "
                            "paper: the observer of Fourati et al. 2014 as published)")


def _parents():
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an error")

    reading = argparse.ArgumentParser(add_help=False)
    g = reading.add_argument_group("reading the recording")
    g.add_argument("--format", choices=INPUT_FORMATS, default="auto",
                   help="recording format (default: from the file: suffix and contents); the reading "
                        "options apply to every recording read (INPUT and --reference REF), orientation "
                        "files are recognised by their columns")
    g.add_argument("--rate", "--rate-hz", dest="rate", type=_positive_float, metavar="HZ",
                   help="nominal sampling rate (Hz); needed for files with neither timestamps nor a rate, "
                        "overrides the file's (timestamps, where present, still give the time steps)")
    g.add_argument("--gyr-unit", choices=("rad/s", "deg/s", "mrad/s"),
                   help="gyroscope unit in the file, or in the gyroscope's file of per-sensor files (default: from "
                        "the column names or units row, else what the data show: gravity turning as the gyroscope "
                        "says; see 'coahrs inspect')")
    g.add_argument("--acc-unit", choices=("m/s2", "g", "mg"),
                   help="accelerometer unit in the file, or in the accelerometer's file (default: from the column "
                        "names, else what the data show: the norm at rest)")
    g.add_argument("--time-unit", choices=("s", "ms", "us", "ns"),
                   help="unit of the time column (default: from its name, else s)")
    g.add_argument("--repeated-times", choices=("first", "mean", "refuse"),
                   help="samples whose time stamp repeats or goes back: keep the first of a repeated stamp, "
                        "average them, or refuse the file (default: keep the first where they are at most "
                        "0.1%% of the rows, else refuse); the samples going back are dropped")
    g.add_argument("--sensor", metavar="LABEL",
                   help="the sensor to read, by its label or ID, in a file of several sensors (APDM: "
                        "'Lumbar', 'Left Foot'...)")
    g.add_argument("--column", action="append", metavar="ROLE=NAME|INDEX", default=[],
                   help="use column NAME for ROLE, or the column at position INDEX, counted from 0 "
                        "(ROLE=INDEX: for a file without column names) (repeatable; roles: time, gyr_x..gyr_z, "
                        "acc_x..acc_z, mag_x..mag_z, quat_w..quat_z, mask, date: the date column of a "
                        "time-of-day column)")

    estimation = argparse.ArgumentParser(add_help=False)
    g = estimation.add_argument_group("estimation")
    g.add_argument("--frame", type=_upper, choices=FRAME_CHOICES,
                   help="earth frame of the estimate (default: the reference's frame if the recording "
                        "has one, else NED)")
    g.add_argument("--no-mag", action="store_true", help="ignore the magnetometer (inclination only)")
    g.add_argument("--mag-location", metavar="LAT,LON[,ALT_KM]",
                   help="take the field's inclination from the IGRF model at this place (degrees, km; needs "
                        "--mag-date and the ppigrf package) instead of learning it from the data")
    g.add_argument("--mag-date", metavar="YYYY-MM-DD", help="date of the recording, for --mag-location")
    g.add_argument("--mag-calibration", metavar="CAL.json",
                   help="hard- and soft-iron calibration applied to the magnetometer before the estimation "
                        "(written by 'coahrs calibrate-mag')")
    _add_variant(g)
    g.add_argument("--params", metavar="FILE.json",
                   help="parameters: a JSON object {name: value}, or a file written by 'coahrs tune'")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set one parameter (repeatable; VALUE is JSON: 0.5, [1,1,2], null); "
                        "overrides --params")
    g.add_argument("--initial-quat", metavar="W,X,Y,Z",
                   help="initial attitude (default: from the first accelerometer/magnetometer sample); "
                        "write --initial-quat=-W,X,Y,Z when W is negative")
    g.add_argument("--initial-gyr-bias", metavar="X,Y,Z",
                   help="the gyroscope's bias to start from (deg/s, the sensor's axes; extended and offline "
                        "variants), e.g. a previous run's gyr_bias output; the estimate goes on learning "
                        "from it (write --initial-gyr-bias=-X,Y,Z when X is negative)")
    g.add_argument("--chunk-samples", type=_positive_int, metavar="N", default=DEFAULT_CHUNK,
                   help="samples read and processed at a time (default: %(default)s); the result "
                        "does not depend on it")

    ref_help = "recording holding the reference attitude (and mask), e.g. a BROAD trial"
    evaluation = argparse.ArgumentParser(add_help=False)
    g = evaluation.add_argument_group("evaluation")
    g.add_argument("--reference", metavar="REF", help=ref_help)
    g.add_argument("--convergence-deg", type=_positive_float, default=5.0, metavar="DEG",
                   help="threshold of the convergence time (default: %(default)s deg)")
    reference = argparse.ArgumentParser(add_help=False)
    g = reference.add_argument_group("reference")
    g.add_argument("--reference", metavar="REF", help=ref_help)
    return common, reading, estimation, evaluation, reference


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    common, reading, estimation, evaluation, reference = _parents()
    parser = argparse.ArgumentParser(
        prog=PROG, formatter_class=_Formatter,
        description=_fill("Attitude and heading from gyroscope, accelerometer and magnetometer recordings, "
                    "with the complementary observer of Fourati et al. (IEEE/ASME Trans. Mechatronics, 2014)."),
        epilog=_MAIN_EPILOG)
    parser.add_argument("--debug", action="store_true", default=False, help="show the traceback of an error")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    params_epilog = _param_epilog()

    p = sub.add_parser(
        "run", parents=[common, reading, estimation], formatter_class=_Formatter,
        help="estimate the orientation of a recording and write it",
        description=_fill("Estimate the orientation of a recording, chunk by chunk, and write time, quaternion "
                    "[w, x, y, z] (sensor to earth), roll/pitch/yaw (deg, ZYX) and, where the recording has "
                    "a reference, the errors err_total_deg, err_heading_deg, err_inclination_deg (BROAD "
                    "definitions). The output format follows the suffix of OUTPUT (.csv, .parquet, .h5); "
                    "the file appears only once it is complete."),
        epilog="examples:\n"
               "  coahrs run trial.hdf5 -o orientation.parquet\n"
               "  coahrs run imu.csv --gyr-unit deg/s --acc-unit g --rate 100 --frame ENU -o out.csv\n"
               "  coahrs run trial.hdf5 --set k_lin=0.5 --set mag_inclination_deg=null -o out.h5\n"
               "  coahrs run tag.csv --variant extended --outputs bias,rest,disturbance,vedba -o out.parquet\n"
               "  coahrs run trial.hdf5 --variant offline -o smoothed.csv\n"
               "  coahrs run Gyroscope.csv Accelerometer.csv Magnetometer.csv -o out.csv\n"
               "  coahrs run sensor-logger-export/ -o out.csv\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", nargs="+",
                   help="recording (CSV, Xsens export, BROAD HDF5, Parquet, NPZ); or one file per sensor "
                        "(gyroscope, accelerometer, optionally magnetometer: phyphox, Sensor Logger, MetaWear, "
                        "x-IMU3), or their folder or zip archive, put on the gyroscope's time stamps")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT", help="orientation file to write")
    p.add_argument("--outputs", metavar="NAME,...", default="",
                   help="extra columns, comma-separated: " + ", ".join(EXTRA_OUTPUTS) +
                        " (gyro bias in deg/s; linear acceleration, ODBA and VeDBA in m/s2 from the estimated "
                        "attitude, the accelerometer taken as m/s2)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "inspect", parents=[common, reading], formatter_class=_Formatter,
        help="say what would be read from recordings, before anything runs",
        description=_fill("Say what would be read from each recording: the format, each column's role, the "
                    "units of the sensors with where they come from and the evidence of the data (gravity "
                    "turning as the gyroscope says, the accelerometer norm at rest, the field's norm), the "
                    "rate and the time base, gaps and repeated time stamps, and the problems that would stop "
                    "'coahrs run'. For the files of one recording (a folder, a zip archive, or several INPUTs "
                    "of which one holds one sensor only): each file, the sensor it holds, its rate and time "
                    "span, and the common time base. Exit status 1 where a file has such a problem."),
        epilog="examples:\n"
               "  coahrs inspect imu.csv\n"
               "  coahrs inspect trials/*.hdf5 --json\n"
               "  coahrs inspect imu.csv --gyr-unit deg/s\n"
               "  coahrs inspect Gyroscope.csv Accelerometer.csv Magnetometer.csv\n"
               "  coahrs inspect phyphox-export/ --json")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="recordings (CSV, Xsens export, BROAD HDF5, Parquet, NPZ), each inspected on its own; "
                        "or the files of one recording with one file per sensor, or their folder or zip archive")
    p.add_argument("--json", action="store_true", help="print a JSON list of one object per file")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser(
        "eval", parents=[common, evaluation, reading, estimation], formatter_class=_Formatter,
        help="errors of an estimate against a reference",
        description=_fill("Errors of an estimate against a reference: BROAD total/heading/inclination RMSE over "
                    "the mask, per-axis Euler errors, quaternion component errors, convergence time. "
                    "ESTIMATE is an orientation file written by 'coahrs run' (give --reference), or a "
                    "recording with sensor data, estimated first with the estimation options."),
        epilog="examples:\n"
               "  coahrs eval trial.hdf5                              estimate, then compare with its reference\n"
               "  coahrs eval orientation.parquet --reference trial.hdf5\n"
               "  coahrs eval trial.hdf5 --json --set k_sat=0.02\n\n" + params_epilog)
    p.add_argument("estimate", metavar="ESTIMATE", help="orientation file, or a recording with a reference")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "plot", parents=[common, reference, reading, estimation], formatter_class=_Formatter,
        help="figures: quaternions, Euler angles, errors, sensors",
        description=_fill("Figures like the paper's Figs. 9-11: quaternion components against the reference and "
                    "their errors, roll/pitch/yaw against the reference and their errors, and the raw "
                    "sensors. INPUT is a recording (estimated first) or an orientation file (with "
                    "--reference to compare). Prints the paths of the files written."),
        epilog="examples:\n"
               "  coahrs plot trial.hdf5 -o figures/\n"
               "  coahrs plot orientation.parquet --reference trial.hdf5 --image-format svg\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", help="recording or orientation file")
    p.add_argument("-o", "--output-dir", default=".", metavar="OUTDIR",
                   help="folder for the figures (default: the current folder)")
    p.add_argument("--image-format", choices=("png", "svg"), default="png", help="image format (default: png)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "report", parents=[common, evaluation, reading, estimation], formatter_class=_Formatter,
        help="one self-contained HTML report",
        description=_fill("One self-contained HTML file: the estimate, its evaluation against the reference, the "
                    "figures and a 3-D view. INPUT is a recording (estimated first) or an orientation file "
                    "(with --reference to evaluate)."),
        epilog="examples:\n"
               "  coahrs report trial.hdf5 -o report.html\n"
               "  coahrs report orientation.parquet --reference trial.hdf5 -o report.html --title 'trial 35'\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", help="recording or orientation file")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.html", help="HTML file to write")
    p.add_argument("--title", help="title of the report (default: from the input's name)")
    p.add_argument("--max-frames", type=_positive_int, default=2000, metavar="N",
                   help="most attitudes in the 3-D view (default: %(default)s)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "bode", parents=[common], formatter_class=_Formatter,
        help="crossover frequencies and the Bode plot of F1 and F2",
        description=_fill("Linearised observer loop (eqs. 18-21): F1 = K/(s+K), the low-pass on the LMA attitude, "
                    "and F2 = s/(s+K), the high-pass on the integrated gyroscope, with K per axis (heading "
                    "and the two tilt axes) for the given parameters. Prints the crossover frequencies and "
                    "saves the Bode plot."),
        epilog="examples:\n"
               "  coahrs bode\n"
               "  coahrs bode --set k_lin=0.5 --set lma_lambda=0.1 -o bode.svg\n"
               "  coahrs bode --params tuned.json --inclination-deg 45 --json\n\n" + params_epilog)
    g = p.add_argument_group("parameters")
    g.add_argument("--params", metavar="FILE.json", help="parameters as a JSON object {name: value}")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set one parameter (repeatable; VALUE is JSON); overrides --params")
    g.add_argument("--inclination-deg", type=float, metavar="DEG",
                   help="magnetic inclination of the reference field (default: the parameter "
                        "mag_inclination_deg if set, else 60 deg)")
    g.add_argument("--no-mag", action="store_true", help="6D operation: no magnetometer rows in the LMA")
    p.add_argument("-o", "--output", default="coahrs-bode.png", metavar="FIGURE",
                   help="Bode plot to write, .png or .svg (default: %(default)s; '' for none)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text")
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser(
        "calibrate-mag", parents=[common, reading], formatter_class=_Formatter,
        help="magnetometer hard- and soft-iron calibration (ellipsoid fit)",
        description=_fill("Fit an ellipsoid to the magnetometer readings of a recording and write the "
                    "calibration calibrated = matrix @ (raw - offset) (hard-iron offset, symmetric soft-iron "
                    "matrix) as JSON, for --mag-calibration of run, eval, plot and report. Prints the fit "
                    "quality: the norm deviation before and after, the coverage of field directions and the "
                    "condition number. Record the sensor turned through as many orientations as possible, "
                    "in a steady field, with everything that moves with it in its place. See "
                    "docs/calibration.md."),
        epilog="examples:\n"
               "  coahrs calibrate-mag tumble.csv -o cal.json\n"
               "  coahrs calibrate-mag tumble.csv -o cal.json --field-norm 49.8 --json\n"
               "  coahrs run trial.csv --mag-calibration cal.json -o orientation.csv")
    p.add_argument("input", metavar="INPUT", help="recording with magnetometer columns")
    p.add_argument("-o", "--output", required=True, metavar="CAL.json", help="calibration file to write")
    p.add_argument("--field-norm", type=_positive_float, metavar="NORM",
                   help="norm of the calibrated field, e.g. the local field in uT (default: the geometric "
                        "mean radius of the fitted ellipsoid, in the unit of the file)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text")
    p.set_defaults(func=cmd_calibrate_mag)

    p = sub.add_parser(
        "demo", parents=[common], formatter_class=_Formatter,
        help="the whole job on the example recording shipped with coahrs",
        description=_fill("Runs the observer (extended variant, default parameters, ENU) on the 60-s excerpt of BROAD "
                    "trial 07 shipped with coahrs (Laidig et al. 2021, CC-BY-4.0), prints the errors against "
                    "the optical reference and writes coahrs-demo-orientation.csv and "
                    "coahrs-demo-report.html."),
        epilog="example:\n  coahrs demo -o demo/")
    p.add_argument("-o", "--output-dir", default=".", metavar="OUTDIR",
                   help="folder for the files (default: the current folder)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "tune", parents=[common, reading], formatter_class=_Formatter,
        help="fit the parameters to recordings with a reference",
        description=_fill("Fit the parameters of a variant to recordings that have a reference attitude: minimises "
                    "the mean over the recordings of the BROAD total RMSE (over each recording's mask) by a "
                    "Latin-hypercube design over the search space, then Nelder-Mead from its best point. "
                    "Prints the default, fitted and held-out scores per recording and writes a parameter file "
                    "for 'coahrs run --params' (with the command line, date, recordings and scores). "
                    "See docs/tuning.md."),
        epilog="examples:\n"
               "  coahrs tune trials/*.hdf5 -o tuned.json --workers 8\n"
               "  coahrs tune a.npz b.npz c.npz --folds loo --max-evals 100 -o tuned.json\n"
               "  coahrs tune trials/*.hdf5 --set lma_lambda=0.5 --set k_lin=0.1 -o tuned.json\n"
               "  coahrs run trial.hdf5 --params tuned.json -o orientation.csv\n\n" + params_epilog)
    p.add_argument("data", nargs="+", metavar="DATA", help="recordings with a reference (BROAD HDF5, CSV, ...)")
    p.add_argument("-o", "--output", required=True, metavar="PARAMS.json", help="parameter file to write")
    g = p.add_argument_group("tuning")
    _add_variant(g)
    g.add_argument("--params", metavar="FILE.json", help="start from these parameters (a JSON object or a "
                                                          "parameter file)")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="start value of a tuned parameter, or a fixed value of any other (repeatable; VALUE "
                        "is JSON); overrides --params")
    g.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="processes scoring recordings in parallel (default: %(default)s); the result does "
                        "not depend on it")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="score on the workers of this Dask cluster instead of local processes (--workers "
                        "is then not used; the workers need coahrs and the DATA files at the same paths); "
                        "the result does not depend on it")
    g.add_argument("--max-evals", type=_positive_int, default=200, metavar="N",
                   help="most parameter sets scored per fit (default: %(default)s)")
    g.add_argument("--folds", choices=("split-half", "loo", "groups", "none"), default="split-half",
                   help="held-out check: fit on half of the recordings and score the other half, both ways "
                        "(split-half, the default), fit on all but one for each one (loo), on all groups but "
                        "one for each group (groups: --groups), or none")
    g.add_argument("--groups", metavar="LABEL,...",
                   help="with --folds groups: each DATA's group, in order (e.g. rotation,rotation,translation,...)")
    g.add_argument("--objective", choices=("total", "heading", "inclination", "inclination_6d"), default="total",
                   help="which BROAD RMSE to minimise; inclination_6d: the inclination of the filter run "
                        "without magnetometer (default: %(default)s)")
    g.add_argument("--tune", metavar="NAME,...",
                   help="search only these parameters of the variant's search space (see docs/tuning.md); "
                        "the others stay at their start values")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser(
        "batch", parents=[common, reading, estimation], formatter_class=_Formatter,
        help="coahrs run on many recordings, in parallel on Dask, resumable",
        description=_fill("Run 'coahrs run' (the same options, outputs and messages) on every INPUT, in "
                    "parallel on Dask: on a local cluster of --workers processes, or on the cluster of "
                    "--scheduler. Each INPUT is written to OUTDIR/STEM.FORMAT, atomically, with a sidecar "
                    "STEM.FORMAT.coahrs.json recording the input's size and modification time and the "
                    "options; a rerun skips the files whose output is complete and up to date, and does "
                    "again those whose input, options or output changed. A file that fails is reported "
                    "with its reason and the others go on; a worker that dies is replaced and its file "
                    "done again elsewhere. Prints a line per finished file on stderr, then a table of "
                    "every file's status (done, skipped, failed and why), samples and seconds, also "
                    "written to OUTDIR/summary.json (or --summary-json).\n\n"
                    "Exit status: 0 when every file is done or skipped, 1 when any file failed, 2 for "
                    "a usage error (then nothing is processed). Needs dask.distributed "
                    "(pip install 'coahrs[batch]')."),
        epilog="examples:\n"
               "  coahrs batch trials/*.hdf5 -o out/\n"
               "  coahrs batch tags/*.csv -o out/ --variant extended --outputs bias,vedba --workers 8\n"
               "  coahrs batch data/*/*.csv -o out/ --keep-tree --output-format csv\n"
               "  coahrs batch trials/*.hdf5 -o out/ --scheduler tcp://10.0.0.5:8786 --params tuned.json\n"
               "  coahrs batch --model leg.toml subjects/*/ -o angles/ --calibration functional\n\n"
               + params_epilog)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="recordings (CSV, Xsens export, BROAD HDF5, "
                                                               "Parquet, NPZ)")
    p.add_argument("-o", "--output-dir", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.add_argument("--outputs", metavar="NAME,...", default="",
                   help="extra columns, as for 'coahrs run': " + ", ".join(EXTRA_OUTPUTS))
    g = p.add_argument_group("batch")
    g.add_argument("--output-format", choices=("parquet", "csv", "h5"),
                   help="format of the orientation files (default: parquet; with --model: csv, the only one)")
    g.add_argument("--workers", type=_positive_int, metavar="N",
                   help="worker processes of the local cluster (default: the number of CPUs, at most one "
                        "per file to do)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this Dask cluster instead (its workers need coahrs, and the inputs and "
                        "OUTDIR at the same paths)")
    g.add_argument("--summary-json", metavar="FILE", help="write the summary here (default: OUTDIR/summary.json)")
    g.add_argument("--force", action="store_true", help="process every file, complete or not")
    g.add_argument("--keep-tree", action="store_true",
                   help="write each output in the folders of its input below their common folder (for "
                        "inputs with the same name in several folders)")
    g = p.add_argument_group("sessions")
    g.add_argument("--model", metavar="MODEL",
                   help="a body model (TOML): every INPUT is then a session folder (a file per sensor, named by "
                        "it), run through 'coahrs joints' to OUTDIR/FOLDER.csv")
    _add_calibration(g)
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser(
        "joints", parents=[common], formatter_class=_Formatter,
        help="joint angles of a body model's session of sensors",
        description=_fill("Joint angles of a session of several sensors on the segments of a body model (a TOML "
                    "file, see docs/body.md): each sensor's orientation by the observer, each segment aligned "
                    "by the calibration chosen (default: the model's mounting where it gives one, else "
                    "functional calibration of the segment's hinge or 2-DoF joint, else a static pose), "
                    "each joint's angles in its convention. INPUT: one file per sensor named by it "
                    "(thigh_imu.csv), a folder of such files, or one file whose columns carry each sensor's "
                    "name as a prefix (thigh_imu_gyr_x, ...). Writes a CSV file (time_s, then "
                    "<joint>_<angle>_deg) and prints every angle's range of motion and every segment's "
                    "calibration with its quality figures. Nothing is written when the run fails."),
        epilog="examples:\n"
               "  coahrs joints examples/models/knee.toml thigh_imu.csv shank_imu.csv -o knee.csv\n"
               "  coahrs joints leg.toml session/ -o leg.csv --calibration static --static-window 0:3\n"
               "  coahrs joints arm.toml --sensor upper_arm_imu=a.csv --sensor forearm_imu=b.csv -o arm.csv "
               "--plot arm.png\n\n" + params_epilog)
    p.add_argument("model", metavar="MODEL", help="body model, a TOML file (examples/models/)")
    p.add_argument("inputs", nargs="*", metavar="INPUT", help="files named by their sensors, a folder of them, "
                                                              "or one file of prefixed columns")
    p.add_argument("-o", "--output", metavar="FILE.csv", help="joints file to write (default: none, the summary only)")
    p.add_argument("--sensor", dest="sensor_file", action="append", default=[], metavar="NAME=FILE",
                   help="the file of sensor NAME (repeatable), for files not named by their sensor")
    p.add_argument("--segments", action="store_true", help="add every segment's quaternion to the file "
                                                            "(<segment>_qw ... _qz)")
    p.add_argument("--plot", metavar="FILE.png", help="write a plot of the joint angles (.png or .svg)")
    p.add_argument("--report", metavar="FILE.html", help="write an HTML page: the chain in 3-D with a time slider, "
                                                        "the joint-angle charts and ranges of motion")
    _add_calibration(p.add_argument_group("calibration"))
    g = p.add_argument_group("reading and estimation")
    g.add_argument("--rate", "--rate-hz", dest="rate", type=_positive_float, metavar="HZ",
                   help="nominal sampling rate (Hz) of every file")
    g.add_argument("--gyr-unit", choices=("rad/s", "deg/s", "mrad/s"), help="gyroscope unit in the files")
    g.add_argument("--acc-unit", choices=("m/s2", "g", "mg"), help="accelerometer unit in the files")
    g.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), help="unit of the time columns")
    g.add_argument("--frame", type=_upper, choices=FRAME_CHOICES, help="earth frame (default: NED)")
    _add_variant(g)
    g.add_argument("--params", metavar="FILE.json", help="parameters: a JSON object, or a file of 'coahrs tune'")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set one parameter (repeatable; VALUE is JSON); overrides --params")
    p.set_defaults(func=cmd_joints)
    return parser


def _add_calibration(g):
    """The calibration options of ``coahrs joints`` and ``coahrs batch --model``."""
    g.add_argument("--calibration", action="append", default=[], metavar="CHOICE|SEGMENT=CHOICE",
                   help="auto (default), model, given, static or functional, for every segment or for one "
                        "(repeatable)")
    g.add_argument("--static-window", metavar="START:END",
                   help="the still stretch of a static calibration (s, on the session's clock; default: found)")
    g.add_argument("--pose", default="npose", metavar="NAME",
                   help="the static pose: npose (every segment upright, the default) or tpose (segments named "
                        "*arm* or *hand* held out to the sides)")
    g.add_argument("--forward", metavar="X,Y,Z",
                   help="the direction the subject faces in the pose, in the earth frame (default: none, only "
                        "the vertical is used and each segment's rotation about it stays free)")
    g.add_argument("--mounting", action="append", default=[], metavar="SEGMENT=W,X,Y,Z",
                   help="the rotation sensor -> segment of a segment calibrated 'given' (repeatable)")
    g.add_argument("--constraint", choices=("auto", "none"), default="auto",
                   help="auto (default): every hinge and 2-DoF joint of the model holds its child sensor's heading "
                        "to its parent's (no drift without magnetometers, no field differences between sensors); "
                        "none: every sensor alone")
    g.add_argument("--clock", choices=("shared", "estimate"), default="shared",
                   help="the sensors share one clock (default), or estimate each one's offset from the rates")


# ------------------------------------------------------------------------------------------------
# Entry point
# ------------------------------------------------------------------------------------------------


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"{PROG}: warning: {one_line(message_of(message, spell_option))}", file=sys.stderr)


def _error(msg) -> None:
    print(f"{PROG}: error: {one_line(msg)}", file=sys.stderr)


def main(argv=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = [PROG, *(str(a) for a in (sys.argv[1:] if argv is None else argv))]
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    debug = bool(getattr(args, "debug", False))
    with warnings.catch_warnings():
        if not debug:
            warnings.showwarning = _show_warning
        try:
            return int(args.func(args) or EXIT_OK)
        except KeyboardInterrupt as exc:
            if debug:
                traceback.print_exception(type(exc), exc, exc.__traceback__)
            _error("interrupted")
            return 130
        except Exception as exc:
            error = exc
        status, msg = classify(error, spell_option)
        if debug:
            traceback.print_exception(type(error), error, error.__traceback__)
        elif status == EXIT_INPUT and msg.startswith("internal error"):
            msg += " (run with --debug for the traceback)"
        _error(msg)
        return status


if __name__ == "__main__":                    # pragma: no cover
    sys.exit(main())
