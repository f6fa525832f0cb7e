"""Runs RING (``imt-ring``) on one kinematic chain; started by bench/ring_peer.py with the python of
a virtual environment that has ``imt-ring`` and its pinned jax (bench/README.md), never imported
by the coahrs side (which has no jax).

    python ring_worker.py INPUT.npz OUTPUT.npz

INPUT holds ``acc`` and ``gyr`` ``(N_sensors, T, 3)`` (m/s², rad/s, sensor axes), ``parents``
``(N_sensors,)`` (the parent array RING calls ``lam``: the index of each sensor's parent, -1 for
the root) and ``rate_hz``. OUTPUT gets ``qhat`` ``(T, N_sensors, 4)``: RING's output as it is
(scalar first), and ``seconds``, the time of the forward pass.
"""

import sys
import time

import numpy as np


def main(argv) -> int:
    if len(argv) != 3:
        print("usage: ring_worker.py INPUT.npz OUTPUT.npz", file=sys.stderr)
        return 2
    with np.load(argv[1]) as data:
        acc, gyr = np.asarray(data["acc"], float), np.asarray(data["gyr"], float)
        parents = tuple(int(p) for p in data["parents"])
        rate_hz = float(data["rate_hz"])
    try:
        import ring  # late: its jax start-up is the slow part, and a bad input is told before it
    except ImportError as exc:
        print(f"{sys.executable} cannot import RING ({exc}): want the python of a venv with imt-ring and "
              "its pinned jax (bench/README.md)", file=sys.stderr)
        return 1

    n, t = acc.shape[0], acc.shape[1]
    # X[t, i] = acc, gyr, joint axis (unknown: zeros, as RING takes it), sampling interval: the
    # layout of the parameters trained at 40-200 Hz (ring.RING with Ts=None, 10 features)
    x = np.zeros((t, n, 10))
    x[:, :, :3] = np.transpose(acc, (1, 0, 2))
    x[:, :, 3:6] = np.transpose(gyr, (1, 0, 2))
    x[:, :, -1] = 1.0 / rate_hz
    t0 = time.perf_counter()
    qhat, _ = ring.RING(lam=None, Ts=None).apply(X=x, lam=parents)
    qhat = np.asarray(qhat, dtype=float)
    np.savez(argv[2], qhat=qhat, seconds=time.perf_counter() - t0)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
