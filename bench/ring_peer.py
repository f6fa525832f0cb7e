"""RING (Bachhuber et al., *RING: a recurrent inertial network for kinematic chains*, ``imt-ring``
on PyPI) as a peer of the joint benchmarks: relative orientations of sensors on a kinematic chain,
6D, from a neural network whose trained weights ship in its wheel.

RING needs jax and pinned versions of haiku and flax, which the coahrs environment does not have:
it runs in a virtual environment of its own (bench/README.md says how to make one), as a
subprocess (bench/ring_worker.py) that reads the inputs from a temporary ``.npz`` and writes its
output to another. This module imports no jax.

Convention (read from the package and checked on OpenAXES): RING's output for a sensor ``i`` with a
parent ``p`` is a Hamilton unit quaternion, scalar first, ``conj(q_p) ⊗ q_i`` in the terms of
coahrs, the sensor's axes seen in its parent's axes (ring's docstring: "the orientation from body
i to parent body lam[i]"); the root's output, its attitude to the earth, is not used here. The
check, on the six synchronised OpenAXES scenarios against the encoders' relative
attitude taken into the sensors' axes (each sensor's mounting on its segment fitted from its
angular rates against its segment's): RING's output as it is is off by 12°–25° on average after
5 s, its conjugate by 93°–130°; and with the output as it is, the hinge's relative rate
``ω_child − R(q)ᵀ ω_parent`` lies on one axis (second to first singular value 0.11–0.16; the
conjugate 0.64–0.72). So no conversion but normalising the rows. (RING's remaining error there is
a tilt of its hinge axis, growing with the hinge angle; its rotation angle is off by 2.5° on average.)
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

WORKER = Path(__file__).with_name("ring_worker.py")
ENV_VAR = "COAHRS_RING_PYTHON"
NOT_INSTALLED = (f"RING: not installed (set {ENV_VAR} to the python of a venv with imt-ring; "
                 "see bench/README.md): skipped")
#: Lines of the worker's stderr quoted when it fails.
STDERR_LINES = 15


class RingError(RuntimeError):
    """The RING worker failed; the message ends with the tail of its stderr."""


def ring_python(path=None, name="path") -> Optional[str]:
    """The python of the RING environment: ``path`` (an argument or option called ``name``), else
    ``$COAHRS_RING_PYTHON``, else None.

    Raises
    ------
    ValueError
        Where the one named is not an executable file (a wrong path is a mistake to tell, not a
        reason to skip RING quietly).
    """
    source, value = (name, path) if path else (ENV_VAR, os.environ.get(ENV_VAR))
    if not value:
        return None
    if not (os.path.isfile(value) and os.access(value, os.X_OK)):
        raise ValueError(f"{source}={value!r}: not an executable python (want the bin/python of a venv "
                         f"with imt-ring; see bench/README.md)")
    return str(value)


def _rows(name, x, n=None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ValueError(f"{name}: want an (N, 3) array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: {a.shape[0]} samples, the first sensor has {n}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: {int(np.sum(~np.isfinite(a).all(axis=1)))} rows not finite (RING takes none)")
    return a


def ring_chain(gyr_list: Sequence, acc_list: Sequence, parents: Sequence[int], rate_hz: float, python=None,
               timeout_s: float = 600.0) -> List[Optional[np.ndarray]]:
    """RING on one kinematic chain of sensors, 6D.

    Parameters
    ----------
    gyr_list, acc_list : sequences of (N, 3) arrays
        Each sensor's angular rate (rad/s) and specific force (m/s², gravity included), in its own
        axes, on one clock.
    parents : sequence of int
        The parent of each sensor (an index before it), -1 for the root; a chain of three is
        ``[-1, 0, 1]``.
    rate_hz : float
        The sampling rate (RING was trained at 40–200 Hz).
    python : str, optional
        The RING environment's python; default :func:`ring_python`.
    timeout_s : float
        How long the worker may run.

    Returns
    -------
    list
        Per sensor, its attitude relative to its parent's, ``conj(q_parent) ⊗ q_sensor``
        ``(N, 4)`` (Hamilton, scalar first: the sensor's axes seen in its parent's); None for a root.
    """
    n = len(parents)
    if len(gyr_list) != n or len(acc_list) != n or n < 2:
        raise ValueError(f"parents: {n} sensors, with {len(gyr_list)} gyroscopes and {len(acc_list)} "
                         "accelerometers (want one of each per sensor, two sensors at least)")
    parents = [int(p) for p in parents]
    if parents[0] != -1 or any(not -1 <= p < i for i, p in enumerate(parents)):
        raise ValueError(f"parents={parents}: want -1 first and each parent an index before its child")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz={rate_hz!r}: want a positive sampling rate")
    m = len(np.asarray(gyr_list[0]))
    gyr = np.stack([_rows(f"gyr_list[{i}]", g, m) for i, g in enumerate(gyr_list)])
    acc = np.stack([_rows(f"acc_list[{i}]", a, m) for i, a in enumerate(acc_list)])
    python = python or ring_python()
    if python is None:
        raise ValueError(f"python=None and ${ENV_VAR} unset: no RING environment to run (bench/README.md)")

    with tempfile.TemporaryDirectory(prefix="coahrs-ring-") as tmp:
        inp, out = Path(tmp) / "input.npz", Path(tmp) / "output.npz"
        np.savez(inp, acc=acc, gyr=gyr, parents=np.array(parents), rate_hz=float(rate_hz))
        try:
            r = subprocess.run([python, str(WORKER), str(inp), str(out)], capture_output=True, text=True,
                               timeout=timeout_s)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise RingError(f"RING worker ({python} {WORKER.name}) did not run: {exc}") from None
        if r.returncode != 0 or not out.is_file():
            tail = "\n".join(r.stderr.strip().splitlines()[-STDERR_LINES:]) or "(nothing on stderr)"
            raise RingError(f"RING worker ({python} {WORKER.name}) failed with exit status {r.returncode}:\n{tail}")
        with np.load(out) as data:
            qhat = np.asarray(data["qhat"], dtype=float)
    if qhat.shape != (m, n, 4) or not np.all(np.isfinite(qhat)):
        raise RingError(f"RING worker returned an output of shape {qhat.shape} (want {(m, n, 4)}) or not finite")
    qhat /= np.linalg.norm(qhat, axis=-1, keepdims=True)
    return [None if p == -1 else qhat[:, i] for i, p in enumerate(parents)]


def ring_relative(gyr_parent, acc_parent, gyr_child, acc_child, rate_hz: float, python=None) -> np.ndarray:
    """The child sensor's attitude relative to the parent sensor's, ``conj(q_parent) ⊗ q_child``
    ``(N, 4)`` (Hamilton, scalar first), by RING on the chain of the two (:func:`ring_chain`)."""
    return ring_chain([gyr_parent, gyr_child], [acc_parent, acc_child], [-1, 0], rate_hz, python=python)[1]
