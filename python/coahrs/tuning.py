"""Tuning: the parameters that minimise the error against a reference, and parameter files.

:func:`tune` fits the parameters of one variant to a set of recordings that have a reference
attitude (BROAD trials, optical motion capture, a simulation):

- the objective is the mean over the recordings of the BROAD total RMSE (deg, over each
  recording's mask; or the heading / inclination RMSE) of :func:`coahrs.estimate` with the
  parameters, estimated in the reference's earth frame;
- the search is a space-filling design (a Latin hypercube, with the start point) over the search
  space, then Nelder–Mead (or Powell) from its best point, in coordinates scaled to [0, 1] per
  parameter (logarithmic for ``"log"`` parameters), bounds enforced by clipping; at most
  ``max_evals`` parameter sets per fit;
- against over-fitting, ``folds="split-half"``, ``"loo"`` or ``"groups"`` (leave one group out:
  rotation, translation, disturbed, ...) fits again on part of the recordings and scores the
  recordings left out (the *held-out* scores);
- recordings run in worker processes (``workers=N``), on a Dask cluster (``scheduler=``) or on
  any ``concurrent.futures``-like executor; the result does not depend on any of them.

:func:`save_params` writes the result as a parameter file (JSON, with provenance) that
:func:`load_params` and ``coahrs run --params`` read; ``coahrs tune`` does all of it from the
command line.  See ``docs/tuning.md``.
"""

from __future__ import annotations

import datetime as _dt
import inspect
import json
import math
import numbers
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .files import AtomicPath, json_safe

__all__ = [
    "tune",
    "TuneResult",
    "SEARCH_SPACES",
    "OBJECTIVES",
    "FOLDS",
    "search_space",
    "validate",
    "evaluate_params",
    "format_summary",
    "save_params",
    "load_params",
    "ParamsFileError",
    "PARAMS_FORMAT",
    "PARAMS_VERSION",
]

#: Default search spaces per variant: ``{name: (low, high, "log" | "lin")}``.  The start point is
#: the variant's default parameters (clipped into the space).
SEARCH_SPACES: Dict[str, Dict[str, Tuple[float, float, str]]] = {
    "paper": {
        "k_sat": (1e-4, 0.1, "log"),            # switching gain, 1/s, the same on all axes
        "k_lin": (1e-3, 10.0, "log"),           # linear gain, 1/s, the same on all axes
        "boundary_layer": (1e-5, 1.0, "log"),   # rho of eq. 13
        "mag_weight": (1e-2, 100.0, "log"),     # magnetometer residual weight
    },
    # The extended variant: the gains per error component, the accelerometer filter, the bias
    # learning and the magnetic-disturbance tests; switches and rarely-touched times stay fixed.
    "extended": {
        "k_sat_incl": (1e-5, 0.1, "log"),        # 1/s
        "k_lin_incl": (0.05, 200.0, "log"),      # 1/s
        "k_sat_head": (1e-5, 0.1, "log"),        # 1/s
        "k_lin_head": (0.005, 2.0, "log"),       # 1/s
        "boundary_layer": (1e-5, 0.05, "log"),
        "acc_filter_tau_s": (0.3, 10.0, "log"),  # s
        "bias_gain": (1e-4, 10.0, "log"),        # 1/s^2
        "rest_acc_th": (0.005, 0.2, "log"),      # fraction of g
        "bias_rest_tau_s": (0.3, 20.0, "log"),   # s
        "mag_disturbed_gain": (0.0, 1.0, "lin"),
        "mag_norm_tol": (0.02, 0.5, "log"),
        "mag_dip_tol_deg": (1.0, 30.0, "log"),   # deg
        "mag_recover_time_s": (0.05, 10.0, "log"),  # s
    },
}
# "offline" runs the extended observer forward and backward: the same parameters, the same space.
SEARCH_SPACES["offline"] = SEARCH_SPACES["extended"]

#: What can be minimised: the fields of :class:`coahrs.metrics.ErrorSummary`.
OBJECTIVES = ("total", "heading", "inclination", "inclination_6d")
#: Held-out schemes (None: no held-out fit).
FOLDS = ("split-half", "loo", "groups", None)
#: Parameter file format name and version written by :func:`save_params`.
PARAMS_FORMAT = "coahrs-params"
PARAMS_VERSION = 1

DEFAULT_MAX_EVALS = 200
_SCALES = ("log", "lin")
_DESIGN_SEED = 0
_SIMPLEX_STEP = 0.15        # initial simplex edge, in [0, 1] coordinates


# ------------------------------------------------------------------------------------------------
# Scoring one recording (top level and picklable: it runs in worker processes)
# ------------------------------------------------------------------------------------------------

#: Recordings loaded by :func:`_init_worker` in a worker process (indexed as in the tuning).
_WORKER_RECORDINGS: list = []
#: Recordings read lazily by path in a process (an executor without initializer, e.g. Dask).
_PATH_CACHE: dict = {}


def _read(path, read_options=None, *, quiet=False):
    from .io import read_recording

    if quiet:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return read_recording(path, **(read_options or {}))
    return read_recording(path, **(read_options or {}))


def _init_worker(sources, read_options=None) -> None:
    """Worker initializer: load the recordings once (paths are read here, Recordings kept)."""
    global _WORKER_RECORDINGS
    _WORKER_RECORDINGS = [_read(s, read_options, quiet=True) if isinstance(s, (str, os.PathLike)) else s
                          for s in sources]


def _recording_of(recording, read_options):
    if isinstance(recording, numbers.Integral) and not isinstance(recording, bool):
        if not 0 <= int(recording) < len(_WORKER_RECORDINGS):
            raise IndexError(f"recording index {recording} not loaded in this process (no initializer ran?)")
        return _WORKER_RECORDINGS[int(recording)]
    if isinstance(recording, (str, os.PathLike)):
        key = (os.path.abspath(os.fspath(recording)), json.dumps(read_options or {}, sort_keys=True, default=str))
        if key not in _PATH_CACHE:
            _PATH_CACHE[key] = _read(key[0], read_options, quiet=True)
        return _PATH_CACHE[key]
    return recording


def _score(rec, params: dict, variant: str, objective: str) -> float:
    """The objective of one recording; +inf where the estimator rejects the parameters."""
    import coahrs
    from .frames import change_frame
    from .metrics import error_summary

    ref_frame = str(getattr(rec, "reference_frame", "ENU") or "ENU").upper()
    frame = ref_frame if ref_frame in coahrs.FRAMES else "NED"
    t_s = getattr(rec, "t_s", None)
    timing = {"timestamps_s": t_s} if t_s is not None else {"rate_hz": rec.rate_hz}
    # "inclination_6d": the inclination of the same filter run without its magnetometer.
    six_d = objective == "inclination_6d"
    metric = "inclination" if six_d else objective
    try:
        q = coahrs.estimate(rec.gyr, rec.acc, None if six_d else rec.mag, frame=frame, variant=variant,
                            **timing, **params)
    except ValueError:
        return math.inf
    if frame != ref_frame:
        q = change_frame(q, frame, ref_frame, keep_invalid=True)
    with np.errstate(invalid="ignore"):
        value = float(getattr(error_summary(q, rec.reference, getattr(rec, "mask", None)), metric))
    return value if math.isfinite(value) else math.inf


def evaluate_params(params: dict, variant: str, recording, objective: str = "total", read_options=None) -> float:
    """Score ``params`` on one recording: the BROAD ``objective`` RMSE (deg), +inf if rejected.

    ``recording`` is a path (read once per process and cached), an index into the recordings a
    worker initializer loaded (:func:`tune`'s own process pool), or a Recording.  A top-level
    function of picklable arguments, so that any executor (a process pool, Dask) can run it.
    """
    return _score(_recording_of(recording, read_options), dict(params), variant, objective)


# ------------------------------------------------------------------------------------------------
# Validation: variant, search space, start point
# ------------------------------------------------------------------------------------------------


def _variants() -> tuple:
    from .observer import VARIANTS

    return tuple(VARIANTS)


def _defaults(variant: str) -> dict:
    from . import observer

    fn = observer.default_params
    try:
        takes_variant = "variant" in inspect.signature(fn).parameters
    except (TypeError, ValueError):          # pragma: no cover - builtins without a signature
        takes_variant = False
    return dict(fn(variant=variant) if takes_variant else fn())


def _check_variant(variant) -> str:
    variants = _variants()
    if variant not in variants:
        raise ValueError(f"variant must be one of {', '.join(map(repr, variants))}, got {variant!r}")
    return variant


def search_space(variant: str = "extended", space=None) -> Dict[str, Tuple[float, float, str]]:
    """The search space, checked: ``space`` or the variant's default from :data:`SEARCH_SPACES`.

    Every entry is ``name: (low, high, "log" | "lin")`` (a pair ``(low, high)`` means "log" when
    ``low > 0``, else "lin"); names must be parameters of the variant.  Raises ``ValueError``.
    """
    _check_variant(variant)
    if space is None:
        if variant not in SEARCH_SPACES:
            raise ValueError(f"no default search space for variant {variant!r}: give space={{name: (low, high, "
                             f"'log' | 'lin')}}")
        space = SEARCH_SPACES[variant]
    if not isinstance(space, dict) or not space:
        raise ValueError(f"space must be a non-empty dict {{name: (low, high, 'log' | 'lin')}}, got {space!r}")
    known = _defaults(variant)
    out = {}
    for name, spec in space.items():
        if name not in known:
            raise ValueError(f"unknown parameter {name!r} in the search space of variant {variant!r}; the "
                             f"parameters are: {', '.join(sorted(known))}")
        if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 3):
            raise ValueError(f"space[{name!r}] must be (low, high, 'log' | 'lin'), got {spec!r}")
        try:
            lo, hi = float(spec[0]), float(spec[1])
        except (TypeError, ValueError):
            raise ValueError(f"space[{name!r}]: low and high must be numbers, got {spec!r}") from None
        scale = spec[2] if len(spec) == 3 else ("log" if lo > 0 else "lin")
        if scale not in _SCALES:
            raise ValueError(f"space[{name!r}]: the scale must be 'log' or 'lin', got {scale!r}")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"space[{name!r}]: need finite low < high, got ({spec[0]!r}, {spec[1]!r})")
        if scale == "log" and lo <= 0:
            raise ValueError(f"space[{name!r}]: a 'log' parameter needs low > 0, got {lo!r}")
        out[name] = (lo, hi, scale)
    return out


def _scalar(name, value):
    """A start value of a tuned parameter as one number (a 3-vector with equal values is fine)."""
    if value is None or isinstance(value, bool):
        raise ValueError(f"start {name}={value!r}: a tuned parameter needs a number")
    arr = np.asarray(value, dtype=float).ravel() if not isinstance(value, str) else None
    if arr is None or arr.size == 0:
        raise ValueError(f"start {name}={value!r}: a tuned parameter needs a number")
    if arr.size > 1 and not np.all(arr == arr[0]):
        raise ValueError(f"start {name}={value!r}: {name} is tuned as one value for all axes; give one number, "
                         f"or leave {name} out of the search space to keep it fixed")
    return float(arr[0])


def validate(variant: str = "extended", space=None, start=None, *, objective: str = "total",
             folds="split-half", workers: int = 1, max_evals: int = DEFAULT_MAX_EVALS, method: str = "Nelder-Mead"):
    """Check the options of :func:`tune` without running anything; returns ``(space, start, fixed)``.

    ``space`` is the checked search space, ``start`` the start value of each tuned parameter,
    ``fixed`` the parameters of ``start`` outside the space (passed unchanged to every estimate).
    Raises ``ValueError`` naming the problem.
    """
    space = search_space(variant, space)
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    _folds(folds)
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if isinstance(max_evals, bool) or not isinstance(max_evals, numbers.Integral) or max_evals < 1:
        raise ValueError(f"max_evals must be a positive integer, got {max_evals!r}")
    if str(method).lower() not in ("nelder-mead", "powell"):
        raise ValueError(f"method must be 'Nelder-Mead' or 'Powell', got {method!r}")
    if start is None:
        start = {}
    if not isinstance(start, dict):
        raise ValueError(f"start must be a dict {{name: value}}, got {type(start).__name__}")
    defaults = _defaults(variant)
    unknown = sorted(set(start) - set(defaults))
    if unknown:
        raise ValueError(f"unknown parameter {unknown[0]!r} in start for variant {variant!r}; the parameters "
                         f"are: {', '.join(sorted(defaults))}")
    fixed = {k: v for k, v in start.items() if k not in space}
    x0 = {}
    for name, (lo, hi, scale) in space.items():
        if name in start:
            v = _scalar(name, start[name])
            if not lo <= v <= hi:
                raise ValueError(f"start {name}={v!r} is outside the search space [{lo:g}, {hi:g}]")
        else:
            try:
                v = min(max(_scalar(name, defaults[name]), lo), hi)
            except (TypeError, ValueError):       # no numeric default (e.g. None): the middle of the range
                v = math.sqrt(lo * hi) if scale == "log" else 0.5 * (lo + hi)
        x0[name] = v
    # The fixed parameters must be accepted by the estimator (two samples at rest: any variant).
    import coahrs

    try:
        coahrs.estimate(np.zeros((2, 3)), np.tile([0.0, 0.0, -9.81], (2, 1)), np.tile([0.25, 0.0, 0.43], (2, 1)),
                        rate_hz=100.0, variant=variant, **fixed)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"start: {exc}") from None
    return space, x0, fixed


def _folds(folds):
    if folds == "none":
        return None
    if folds not in FOLDS:
        raise ValueError(f"folds must be 'split-half', 'loo', 'groups' or None, got {folds!r}")
    return folds


def _groups(folds, groups, n):
    """The recordings' group labels (``folds="groups"``), checked: one per recording, two groups at least."""
    if folds != "groups":
        if groups is not None:
            raise ValueError("groups belongs to folds='groups' (leave one group out)")
        return None
    if groups is None or isinstance(groups, str):
        raise ValueError(f"folds='groups' needs groups: one label per recording, got {groups!r}")
    labels = [str(g) for g in groups]
    if len(labels) != n:
        raise ValueError(f"groups has {len(labels)} labels for {n} recordings: give one per recording")
    if len(set(labels)) < 2:
        raise ValueError(f"folds='groups' needs at least 2 groups, got {sorted(set(labels))}")
    return labels


# ------------------------------------------------------------------------------------------------
# Recordings
# ------------------------------------------------------------------------------------------------


@dataclass
class _Item:
    rec: object
    label: str            # path as given, or "recordings[i]" / the Recording's name
    path: Optional[str]   # absolute path, when read from a file


def _load(recordings, read_options) -> List[_Item]:
    from .io import RecordingError

    if isinstance(recordings, (str, os.PathLike)) or hasattr(recordings, "gyr"):
        recordings = [recordings]
    try:
        recordings = list(recordings)
    except TypeError:
        raise ValueError(f"recordings must be a list of paths or Recordings, got {type(recordings).__name__}") from None
    if not recordings:
        raise ValueError("no recordings: tuning needs at least one recording with a reference attitude")
    items = []
    for i, r in enumerate(recordings):
        if isinstance(r, (str, os.PathLike)):
            label, path = os.fspath(r), os.path.abspath(os.fspath(r))
            rec = _read(r, read_options)
        elif all(hasattr(r, a) for a in ("gyr", "acc", "reference", "rate_hz")):
            rec, path = r, None
            label = str(getattr(r, "name", "") or getattr(r, "source", "") or f"recordings[{i}]")
        else:
            raise ValueError(f"recordings[{i}]: expected a path or a coahrs.io.Recording, got {type(r).__name__}")
        where = label if path is not None else f"recordings[{i}] ({label})"
        if rec.reference is None:
            raise RecordingError(where, "the recording has no reference attitude; tuning needs one (e.g. a BROAD "
                                        "trial, or quat_w..quat_z columns)")
        ref = np.asarray(rec.reference, dtype=float)
        ok = np.all(np.isfinite(ref), axis=1) if ref.ndim == 2 and ref.shape[1] == 4 else np.zeros(0, bool)
        if ref.shape != (len(rec), 4):
            raise RecordingError(where, f"the reference has shape {ref.shape}, expected ({len(rec)}, 4)")
        if rec.mask is not None:
            ok = ok & np.asarray(rec.mask, dtype=bool)
        if not np.any(ok):
            raise RecordingError(where, "no sample has both a reference attitude and the mask set: nothing to score")
        items.append(_Item(rec, label, path))
    return items


# ------------------------------------------------------------------------------------------------
# The search
# ------------------------------------------------------------------------------------------------


class _Space:
    """Parameters <-> coordinates in [0, 1] (logarithmic for "log" parameters)."""

    def __init__(self, space: dict, defaults: dict):
        self.names = list(space)
        self.lo = np.array([space[n][0] for n in self.names])
        self.hi = np.array([space[n][1] for n in self.names])
        self.log = np.array([space[n][2] == "log" for n in self.names])
        self.integer = [isinstance(defaults.get(n), numbers.Integral) and not isinstance(defaults.get(n), bool)
                        for n in self.names]
        self.a = np.where(self.log, np.log(np.where(self.log, self.lo, 1.0)), self.lo)
        self.b = np.where(self.log, np.log(np.where(self.log, self.hi, 1.0)), self.hi)
        self._pinned: Dict[bytes, dict] = {}

    def pin(self, values: dict) -> np.ndarray:
        """The coordinates of ``values``; :meth:`params` maps them back to exactly ``values``."""
        z = self.to_unit(values)
        self._pinned[z.tobytes()] = self._typed(np.array([values[n] for n in self.names], dtype=float))
        return z

    def _typed(self, v) -> dict:
        return {n: (int(round(x)) if integer else float(x)) for n, x, integer in zip(self.names, v, self.integer)}

    def to_unit(self, values: dict) -> np.ndarray:
        v = np.array([values[n] for n in self.names], dtype=float)
        u = np.where(self.log, np.log(np.where(self.log, v, 1.0)), v)
        return np.clip((u - self.a) / (self.b - self.a), 0.0, 1.0)

    def params(self, z) -> dict:
        z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
        pinned = self._pinned.get(z.tobytes())
        if pinned is not None:
            return dict(pinned)
        u = self.a + z * (self.b - self.a)
        return self._typed(np.clip(np.where(self.log, np.exp(u), u), self.lo, self.hi))

    def at_bound(self, values: dict, tol: float = 1e-3) -> List[str]:
        z = self.to_unit(values)
        return [n for n, zi in zip(self.names, z) if zi <= tol or zi >= 1.0 - tol]


def _design(d: int, n: int) -> np.ndarray:
    """A centred Latin hypercube of ``n`` points in [0, 1]^d (fixed seed: the same every run)."""
    if n <= 0:
        return np.zeros((0, d))
    rng = np.random.default_rng(_DESIGN_SEED)
    return np.column_stack([(rng.permutation(n) + 0.5) / n for _ in range(d)])


def _key(params: dict) -> str:
    return json.dumps(params, sort_keys=True, default=repr)


class _Runner:
    """Scores (parameter set, recording) pairs in-process or on an executor, each pair once."""

    def __init__(self, items, variant, objective, executor, keys, read_options, progress):
        self.items = items
        self.variant = variant
        self.objective = objective
        self.executor = executor
        self.keys = keys
        self.read_options = read_options
        self.progress = progress
        self.cache: Dict[Tuple[str, int], float] = {}
        self.runs = 0
        self.total = 0

    def _tick(self):
        self.runs += 1
        if self.progress is not None:
            self.progress(self.runs, max(self.total, self.runs))

    def scores(self, param_sets: Sequence[dict], indices: Sequence[int]) -> np.ndarray:
        """``(len(param_sets), len(indices))`` scores, computed where not cached."""
        todo: Dict[Tuple[str, int], dict] = {}
        for p in param_sets:
            k = _key(p)
            for i in indices:
                if (k, i) not in self.cache:
                    todo.setdefault((k, i), p)
        todo = [(k, i, p) for (k, i), p in todo.items()]
        if self.executor is None:
            for k, i, p in todo:
                self.cache[(k, i)] = _score(self.items[i].rec, p, self.variant, self.objective)
                self._tick()
        else:
            futures = [(k, i, self.executor.submit(evaluate_params, p, self.variant, self.keys[i], self.objective,
                                                   self.read_options)) for k, i, p in todo]
            for k, i, fut in futures:
                self.cache[(k, i)] = float(fut.result())
                self._tick()
        return np.array([[self.cache[(_key(p), i)] for i in indices] for p in param_sets], dtype=float)


class _DaskExecutor:
    """The ``submit``/``shutdown`` of an executor over a ``distributed.Client`` of the cluster at
    ``address`` (every submission a task of its own: ``pure=False``)."""

    def __init__(self, address: str):
        from .batch import dask_client

        self._context = dask_client(address)
        self.client = self._context.__enter__()

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def scatter(self, data):
        return self.client.scatter(data, broadcast=True)

    def shutdown(self):
        self._context.__exit__(None, None, None)


def _mean(row) -> float:
    row = np.asarray(row, dtype=float)
    if not np.all(np.isfinite(row)):
        return math.inf
    return float(np.sum(row) / row.size)       # the same operations whatever the executor


class _Budget(Exception):
    pass


@dataclass
class _Fit:
    z: np.ndarray
    score: float
    evals: int
    message: str


def _fit(runner: _Runner, space: _Space, fixed: dict, indices, design_z, max_evals, method) -> _Fit:
    """Design points (the start first), then the local optimiser from the best; ``max_evals`` cap."""
    from scipy.optimize import minimize

    seen: Dict[bytes, float] = {}
    best = {"z": None, "f": math.inf}

    def point(z):
        return {**fixed, **space.params(z)}

    def record(z, f):
        seen[z.tobytes()] = f
        if f < best["f"] or best["z"] is None:
            best["z"], best["f"] = z.copy(), f

    design_z = design_z[:max_evals]
    rows = runner.scores([point(z) for z in design_z], indices)
    for z, row in zip(design_z, rows):
        record(np.clip(z, 0.0, 1.0), _mean(row))
    if not math.isfinite(best["f"]):
        raise ValueError("no parameter set of the design gave a finite score (the estimator rejected every one, "
                         "or the estimate never matched the reference): check the search space")
    budget = max_evals - len(seen)
    message = "evaluation budget used by the design" if budget <= 0 else ""

    def objective(z):
        z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
        b = z.tobytes()
        if b in seen:
            return seen[b]
        if len(seen) >= max_evals:
            raise _Budget()
        f = _mean(runner.scores([point(z)], indices)[0])
        record(z, f)
        return f if math.isfinite(f) else 1e300

    if budget > 0:
        z0 = best["z"].copy()
        d = len(z0)
        opts = {"maxfev": 4 * max_evals + 50}
        try:
            if str(method).lower() == "powell":
                res = minimize(objective, z0, method="Powell", bounds=[(0.0, 1.0)] * d,
                               options={**opts, "xtol": 1e-3, "ftol": 1e-5})
            else:
                simplex = [z0]
                for j in range(d):
                    v = z0.copy()
                    v[j] = v[j] + _SIMPLEX_STEP if v[j] + _SIMPLEX_STEP <= 1.0 else v[j] - _SIMPLEX_STEP
                    simplex.append(v)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    res = minimize(objective, z0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                                   options={**opts, "initial_simplex": np.array(simplex),
                                            "xatol": 1e-3, "fatol": 1e-4})
            message = str(res.message)
        except _Budget:
            message = f"stopped at max_evals={max_evals}"
    return _Fit(best["z"], best["f"], len(seen), message)


# ------------------------------------------------------------------------------------------------
# The result
# ------------------------------------------------------------------------------------------------


@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    variant : str
    params : dict
        The parameters fitted on all recordings (the tuned ones, and the fixed ones of ``start``).
    score : float
        Mean objective (deg) over all recordings with ``params``.
    recordings : list of str
        The recordings (paths as given, or names), in order.
    per_recording : list of float
        Each recording's score with ``params``.
    baseline_score, baseline_per_recording
        The same with the default parameters.
    start_params, start_score
        The start point of the search and its mean score.
    folds : str or None
        "split-half", "loo", "groups" or None.
    groups : list of str or None
        With ``folds="groups"``: each recording's group.
    held_out : list of float, or None
        Each recording's score with the parameters fitted without it (None without folds).
    held_out_score : float or None
        Their mean: an estimate of the score on recordings not tuned on.
    fold_params : list of dict
        The parameters of each held-out fit; ``fold_train`` / ``fold_test`` their recordings (indices).
    n_evals : int
        Parameter sets scored, over all fits (and the baseline).
    n_runs : int
        Estimator runs (parameter set × recording) actually computed.
    seconds : float
        Wall-clock time.
    objective : str
    space : dict
    at_bound : list of str
        Fitted parameters at the edge of the search space (widen it and tune again).
    message : str
        How the local search of the fit on all recordings ended.
    """

    variant: str
    params: dict
    score: float
    recordings: List[str]
    per_recording: List[float]
    baseline_score: float
    baseline_per_recording: List[float]
    start_params: dict
    start_score: float
    folds: Optional[str]
    held_out: Optional[List[float]]
    held_out_score: Optional[float]
    fold_params: List[dict] = field(default_factory=list)
    fold_train: List[List[int]] = field(default_factory=list)
    fold_test: List[List[int]] = field(default_factory=list)
    n_evals: int = 0
    n_runs: int = 0
    seconds: float = 0.0
    objective: str = "total"
    space: dict = field(default_factory=dict)
    at_bound: List[str] = field(default_factory=list)
    message: str = ""
    groups: Optional[List[str]] = None

    def as_dict(self) -> dict:
        """Everything as plain JSON-safe Python (non-finite numbers as None)."""
        return json_safe({
            "variant": self.variant, "params": self.params, "score": self.score, "objective": self.objective,
            "recordings": self.recordings, "per_recording": self.per_recording,
            "baseline_score": self.baseline_score, "baseline_per_recording": self.baseline_per_recording,
            "start_params": self.start_params, "start_score": self.start_score, "folds": self.folds,
            "groups": self.groups, "held_out": self.held_out, "held_out_score": self.held_out_score, "fold_params": self.fold_params,
            "fold_train": self.fold_train, "fold_test": self.fold_test, "n_evals": self.n_evals,
            "n_runs": self.n_runs, "seconds": self.seconds,
            "space": {k: list(v) for k, v in self.space.items()}, "at_bound": self.at_bound,
            "message": self.message,
        })

    def provenance(self, command=None) -> dict:
        """The ``provenance`` block of the parameter file (``command``: the command line, if any)."""
        from . import __version__

        return json_safe({
            "command": command,
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "coahrs_version": __version__,
            "recordings": self.recordings,
            "objective": f"mean BROAD {self.objective} RMSE (deg)",
            "score": self.score,
            "baseline": self.baseline_score,
            "folds": self.folds,
            "groups": self.groups,
            "held_out": self.held_out_score,
            "held_out_per_recording": self.held_out,
            "per_recording": self.per_recording,
            "space": {k: list(v) for k, v in self.space.items()},
            "n_evals": self.n_evals,
            "seconds": round(self.seconds, 3),
        })

    def format_table(self) -> str:
        """Per-recording table: default, fitted and held-out scores (deg)."""
        width = max([len("recording")] + [len(r) for r in self.recordings])
        ho = self.held_out is not None
        head = f"  {'recording':<{width}}  {'default':>8}  {'fitted':>8}" + (f"  {'held-out':>8}" if ho else "")
        lines = [head]
        for i, name in enumerate(self.recordings):
            line = f"  {name:<{width}}  {self.baseline_per_recording[i]:>8.3f}  {self.per_recording[i]:>8.3f}"
            if ho:
                line += f"  {self.held_out[i]:>8.3f}"
            lines.append(line)
        line = f"  {'mean':<{width}}  {self.baseline_score:>8.3f}  {self.score:>8.3f}"
        if ho:
            line += f"  {self.held_out_score:>8.3f}"
        lines.append(line)
        return "\n".join(lines)


_FOLDS_TEXT = {"split-half": "split-half: fitted on the even-numbered recordings, scored on the odd ones, and "
                             "vice versa",
               "loo": "leave-one-out: each recording scored with the parameters fitted on the others",
               "groups": "leave-one-group-out: each group's recordings scored with the parameters fitted on the "
                         "other groups"}


def _fmt_params(params: dict) -> str:
    def one(v):
        return f"{v:.4g}" if isinstance(v, float) else json.dumps(json_safe(v))

    return ", ".join(f"{k}={one(v)}" for k, v in params.items())


def format_summary(result: TuneResult) -> str:
    """The text ``coahrs tune`` prints: scores, the per-recording table, held-out, parameters."""
    n = len(result.recordings)
    lines = [f"Tuned variant {result.variant} on {n} recording{'s' if n != 1 else ''}: mean BROAD "
             f"{result.objective} RMSE (deg) over each recording's mask",
             f"  default parameters  {result.baseline_score:8.3f}",
             f"  start               {result.start_score:8.3f}",
             f"  fitted              {result.score:8.3f}   ({result.n_evals} parameter sets, {result.n_runs} "
             f"estimator runs, {result.seconds:.1f} s; {result.message})",
             "", result.format_table(), ""]
    if result.held_out is not None:
        lines.append(f"Held-out mean {result.held_out_score:.3f} deg ({_FOLDS_TEXT[result.folds]}): what to "
                     f"expect on recordings not tuned on.")
    else:
        lines.append("No held-out check (folds none): the fitted score is measured on the recordings tuned on.")
    lines.append("Parameters: " + _fmt_params(result.params))
    if result.at_bound:
        lines.append(f"Note: {', '.join(result.at_bound)} ended at the edge of the search space; widen it "
                     f"(tune(space=...)) or fix the value with --set.")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------
# tune
# ------------------------------------------------------------------------------------------------


def _fold_sets(n: int, folds, groups=None) -> List[Tuple[List[int], List[int]]]:
    if folds is None:
        return []
    if n < 2:
        raise ValueError(f"folds={folds!r} needs at least 2 recordings (got {n}); use folds=None")
    if folds == "groups":
        names = list(dict.fromkeys(groups))        # in order of first appearance
        return [([j for j in range(n) if groups[j] != g], [j for j in range(n) if groups[j] == g]) for g in names]
    if folds == "loo":
        return [([j for j in range(n) if j != i], [i]) for i in range(n)]
    a, b = list(range(0, n, 2)), list(range(1, n, 2))       # interleaved halves
    return [(a, b), (b, a)]


def tune(recordings, *, variant: str = "extended", space=None, start=None, workers: int = 1,
         max_evals: int = DEFAULT_MAX_EVALS, folds="split-half", objective: str = "total",
         progress: Optional[Callable[[int, int], None]] = None, executor=None, method: str = "Nelder-Mead",
         read_options: Optional[dict] = None, scheduler: Optional[str] = None, groups=None) -> TuneResult:
    """Fit the parameters of ``variant`` to recordings with a reference attitude.

    Parameters
    ----------
    recordings : sequence of paths or :class:`coahrs.io.Recording`
        Each must have a reference (``rec.reference``); errors count over ``rec.mask``.  Paths are
        read with :func:`coahrs.io.read_recording` (``read_options`` as its keywords).
    variant : str
        One of :data:`coahrs.VARIANTS` (default ``"extended"``, as :func:`coahrs.estimate`).
    space : dict, optional
        ``{name: (low, high, "log" | "lin")}``; default ``SEARCH_SPACES[variant]``.  Vector gains
        (``k_sat``, ``k_lin``) are tuned as one value for all axes.
    start : dict, optional
        Start values of tuned parameters (default: the variant's defaults, clipped into the
        space); entries not in the space are fixed parameters passed to every estimate.
    workers : int
        Processes scoring recordings in parallel (1: in this process).  Ignored with ``executor``
        or ``scheduler``.
    max_evals : int
        Most parameter sets scored per fit (design and local search together).
    folds : {"split-half", "loo", "groups", None}
        Held-out scheme: fit on the even-numbered recordings and score the odd ones and vice
        versa; fit on all but one, for each one; fit on all groups but one, for each group
        (``groups``); or no held-out fit.
    groups : sequence of str, optional
        With ``folds="groups"``: each recording's group (e.g. BROAD's rotation, translation and
        disturbed trials), one label per recording.
    objective : {"total", "heading", "inclination"}
        Which BROAD RMSE is averaged over the recordings.
    progress : callable, optional
        ``progress(done, total)`` after each estimator run (``total`` an upper bound).
    executor : concurrent.futures.Executor-like, optional
        Anything with ``submit(fn, *args)`` returning futures; :func:`evaluate_params` runs on it
        with the recording's path (or the Recording itself when not given by path).
    method : {"Nelder-Mead", "Powell"}
        The local optimiser.
    read_options : dict, optional
        Keywords of ``read_recording`` (``rate_hz``, ``gyr_unit``, ...) for the paths.
    scheduler : str, optional
        Address of a Dask scheduler (``"tcp://HOST:PORT"``): the recordings are scored on its
        workers (needs ``dask[distributed]``; the workers need coahrs and the recordings' paths,
        each worker process reads a recording once; Recordings given as objects are sent to the
        workers once).  Ignored with ``executor``.

    Returns
    -------
    TuneResult

    Raises
    ------
    ValueError
        Bad options (variant, space, start, folds, objective), no recordings, a recording without
        a reference (a :class:`coahrs.io.RecordingError` naming the file), or no finite score.
    """
    t0 = time.perf_counter()
    folds = _folds(folds)
    space, x0, fixed = validate(variant, space, start, objective=objective, folds=folds, workers=workers,
                                max_evals=max_evals, method=method)
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler must be the address of a Dask scheduler, e.g. 'tcp://HOST:PORT'; got {scheduler!r}")
    items = _load(recordings, read_options)
    labels = _groups(folds, groups, len(items))
    fold_sets = _fold_sets(len(items), folds, labels)
    sp = _Space(space, _defaults(variant))
    n = len(items)
    all_idx = list(range(n))

    n_lhs = min(max_evals - 1, max(2 * len(sp.names), max_evals // 3))
    design_z = np.vstack([sp.pin(x0)[None, :], _design(len(sp.names), n_lhs)])
    n_fits = 1 + len(fold_sets)

    own_pool = None
    if executor is not None:
        keys = [it.path if it.path is not None else it.rec for it in items]
    elif scheduler is not None:
        own_pool = _DaskExecutor(scheduler)
        executor = own_pool
        keys = [it.path if it.path is not None else own_pool.scatter(it.rec) for it in items]
    elif workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        sources = [it.path if it.path is not None else it.rec for it in items]
        own_pool = ProcessPoolExecutor(max_workers=int(workers), initializer=_init_worker,
                                       initargs=(sources, read_options))
        executor, keys = own_pool, list(range(n))
    else:
        keys = list(range(n))
    runner = _Runner(items, variant, objective, executor, keys, read_options, progress)
    local = max(0, max_evals - len(design_z))
    runner.total = n + len(design_z) * n + local * n + sum(local * len(tr) + len(te) for tr, te in fold_sets)
    try:
        baseline = runner.scores([{}], all_idx)[0]
        runner.scores([{**fixed, **sp.params(z)} for z in design_z], all_idx)     # all at once, in parallel
        full = _fit(runner, sp, fixed, all_idx, design_z, max_evals, method)
        fitted = {**fixed, **sp.params(full.z)}
        per_rec = runner.scores([fitted], all_idx)[0]
        start_params = {**fixed, **sp.params(design_z[0])}
        start_row = runner.scores([start_params], all_idx)[0]
        held_out, fold_params, evals = None, [], 1 + full.evals
        if fold_sets:
            held = np.full(n, np.nan)
            for train, test in fold_sets:
                f = _fit(runner, sp, fixed, train, design_z, max_evals, method)
                evals += f.evals
                p = {**fixed, **sp.params(f.z)}
                fold_params.append(p)
                held[test] = runner.scores([p], test)[0]
            held_out = [float(v) for v in held]
    finally:
        if own_pool is not None:
            own_pool.shutdown()
    if progress is not None:
        progress(runner.runs, runner.runs)
    return TuneResult(
        variant=variant, params=fitted, score=_mean(per_rec), recordings=[it.label for it in items],
        per_recording=[float(v) for v in per_rec], baseline_score=_mean(baseline),
        baseline_per_recording=[float(v) for v in baseline], start_params=start_params,
        start_score=_mean(start_row), folds=folds, groups=labels, held_out=held_out,
        held_out_score=None if held_out is None else _mean(held_out), fold_params=fold_params,
        fold_train=[list(tr) for tr, _ in fold_sets], fold_test=[list(te) for _, te in fold_sets],
        n_evals=evals, n_runs=runner.runs, seconds=time.perf_counter() - t0, objective=objective,
        space=space, at_bound=sp.at_bound(fitted), message=full.message)


# ------------------------------------------------------------------------------------------------
# Parameter files
# ------------------------------------------------------------------------------------------------


class ParamsFileError(ValueError):
    """A parameter file that cannot be used; the message starts with ``"{path}:{line}:{col}: "``.

    ``syntax`` is True when the file is not readable JSON (as opposed to JSON of the wrong shape).
    """

    def __init__(self, path, problem, line=None, column=None, *, syntax=False):
        self.path, self.problem, self.line, self.column, self.syntax = str(path), problem, line, column, syntax
        loc = self.path + (f":{line}" if line is not None else "") + (f":{column}" if column is not None else "")
        super().__init__(f"{loc}: {problem}")

    def __reduce__(self):
        return (_rebuild_params_error, (self.path, self.problem, self.line, self.column, self.syntax))


def _rebuild_params_error(path, problem, line, column, syntax):
    return ParamsFileError(path, problem, line, column, syntax=syntax)


def _position(text: str, key: str, after: int = 0) -> Tuple[int, int]:
    """Line and column (1-based) of ``"key"`` in the JSON text (1:1 when not found)."""
    i = text.find(json.dumps(key), after)
    if i < 0:
        return 1, 1
    return text.count("\n", 0, i) + 1, i - (text.rfind("\n", 0, i) + 1) + 1


def _json_value(name, value):
    """A parameter value as JSON: numbers, lists of numbers (tuples, arrays), nested lists, None."""
    v = json_safe(value)

    def ok(x):
        if x is None or isinstance(x, (bool, int, float, str)):
            return not (isinstance(x, float) and not math.isfinite(x))
        return isinstance(x, list) and all(ok(y) for y in x)

    if not ok(v) or (isinstance(value, float) and not math.isfinite(value)):
        raise ValueError(f"parameter {name}={value!r} cannot be written to a parameter file (finite numbers, "
                         f"lists of them or None only)")
    return v


def save_params(path, params: dict, *, variant: str, provenance: Optional[dict] = None) -> None:
    """Write a parameter file atomically (a temporary file in the same folder, renamed into place).

    ``{"format": "coahrs-params", "version": 1, "variant": ..., "params": {...}, "provenance":
    {...}}``; :func:`load_params` and ``coahrs run --params`` read it.
    """
    if not isinstance(params, dict):
        raise ValueError(f"params must be a dict {{name: value}}, got {type(params).__name__}")
    if not isinstance(variant, str) or not variant:
        raise ValueError(f"variant must be a non-empty string, got {variant!r}")
    doc = {"format": PARAMS_FORMAT, "version": PARAMS_VERSION, "variant": variant,
           "params": {str(k): _json_value(k, v) for k, v in params.items()}}
    if provenance is not None:
        if not isinstance(provenance, dict):
            raise ValueError(f"provenance must be a dict, got {type(provenance).__name__}")
        doc["provenance"] = json_safe(provenance)
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    with AtomicPath(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def load_params(path) -> Tuple[Optional[str], dict]:
    """Read a parameter file: ``(variant or None, params)``.

    Accepts the format of :func:`save_params` and a plain JSON object ``{name: value}`` (variant
    None).  Problems raise :class:`ParamsFileError` (``"path:line:col: problem"``); a missing
    file ``FileNotFoundError``.  The names and values are not checked here (the estimator does).
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise ParamsFileError(p, "is a folder, not a parameter file", syntax=True) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ParamsFileError(p, "not UTF-8 text", line, exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1,
                              syntax=True) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParamsFileError(p, f"not valid JSON: {exc.msg}", exc.lineno, exc.colno, syntax=True) from None
    except RecursionError:
        raise ParamsFileError(p, "JSON nested too deeply: not a parameter file", syntax=True) from None
    except ValueError as exc:  # e.g. an integer literal beyond Python's digit limit
        raise ParamsFileError(p, f"not valid JSON: {exc}", syntax=True) from None
    if not isinstance(data, dict):
        raise ParamsFileError(p, f"a parameter file holds one JSON object {{\"name\": value, ...}}, got a JSON "
                                 f"{type(data).__name__}", 1, 1)
    if "format" not in data:
        return None, data
    if data["format"] != PARAMS_FORMAT:
        raise ParamsFileError(p, f"unknown format {data['format']!r} (expected {PARAMS_FORMAT!r}, or a plain "
                                 f"object {{\"name\": value}})", *_position(text, "format"))
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise ParamsFileError(p, f"\"version\" must be an integer, got {version!r}", *_position(text, "version"))
    if version > PARAMS_VERSION:
        raise ParamsFileError(p, f"format version {version} is newer than this coahrs reads ({PARAMS_VERSION}); "
                                 f"update coahrs", *_position(text, "version"))
    variant = data.get("variant")
    if variant is not None and (not isinstance(variant, str) or not variant):
        raise ParamsFileError(p, f"\"variant\" must be a string, got {variant!r}", *_position(text, "variant"))
    if "params" not in data:
        raise ParamsFileError(p, "no \"params\" object", 1, 1)
    params = data["params"]
    if not isinstance(params, dict):
        raise ParamsFileError(p, f"\"params\" must be a JSON object {{\"name\": value}}, got a JSON "
                                 f"{type(params).__name__}", *_position(text, "params"))
    return variant, params
