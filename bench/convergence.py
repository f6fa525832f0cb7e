"""Convergence: how long until the estimate stays within 5° of the truth, from a wrong start.

    python bench/convergence.py [--seeds 20] [--duration 60]

Simulator, 100 Hz, MTi noise and bias (:class:`coahrs.sim.SensorModel`), 9D. Three starts:

- ``wrong start, at rest``: a stationary sensor, ``initial_quat`` 60-179° off about a random axis;
- ``wrong start, in motion``: a random rotation (up to 90 °/s), the same wrong start;
- ``start from data, in motion``: no initial attitude (the first samples decide, as for VQF,
  which has no initial attitude and appears on this row only).

Printed per variant, median / 90th percentile / maximum over the seeds: the time (s) until the
total attitude error is first below 5° ("reached") and after which it stays below ("stays"; the
recording's length where it never does), next to VQF's on the row it applies to. The paper
variant runs as published and with its initialisation phase (``init_time_s=3``); it has no gyro
bias estimate, so a bias of the simulator's size takes it past 5° again within a minute whatever
its start ("stays" then says the bias, not the start). The issue-17 targets: within 5° in <= 3 s
at rest, <= 5 s in motion.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors
from coahrs.quaternion import quat_from_rotvec, quat_mul

RATE_HZ = 100.0
LIMIT_DEG = 5.0


def settle_time(q, truth, duration_s) -> float:
    e = np.degrees(attitude_errors(q, truth).total)
    bad = np.nonzero(e > LIMIT_DEG)[0]
    return 0.0 if bad.size == 0 else min((bad[-1] + 1) / RATE_HZ, duration_s)


def reach_time(q, truth, duration_s) -> float:
    e = np.degrees(attitude_errors(q, truth).total)
    good = np.nonzero(e <= LIMIT_DEG)[0]
    return duration_s if good.size == 0 else good[0] / RATE_HZ


#: (column, variant, parameters)
METHODS = (("extended", "extended", {}), ("paper", "paper", {}), ("paper, init_time_s=3", "paper", {"init_time_s": 3.0}))


def vqf_estimate():
    try:
        from vqf import VQF
    except ImportError:
        print("vqf not installed (pip install vqf): its column is left out", file=sys.stderr)
        return None

    def run(m):
        c = [np.ascontiguousarray(x, dtype=float) for x in (m.gyr, m.acc, m.mag)]
        return coahrs.from_convention(VQF(1.0 / RATE_HZ).updateBatch(*c)["quat9D"], "vqf", frame="ENU")
    return run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args(argv)
    t0 = time.time()
    rng = np.random.default_rng(0)
    vqf = vqf_estimate()
    cols = [m[0] for m in METHODS] + (["vqf"] if vqf else [])
    print(f"Time (s) until the total error is below {LIMIT_DEG:g} deg (reached) and after which it stays there "
          f"(stays): median / 90 % / max over {args.seeds} seeds ({args.duration:g} s at {RATE_HZ:g} Hz, 9D, MTi "
          f"noise and bias)")
    print(f"{'start':30s} {'':7s} " + " ".join(f"{c:>22s}" for c in cols))
    for start in ("wrong start, at rest", "wrong start, in motion", "start from data, in motion"):
        times = {c: ([], []) for c in cols}
        for seed in range(args.seeds):
            traj = (sim.stationary(args.duration, RATE_HZ, frame="ENU", seed=seed) if "rest" in start
                    else sim.random_rotation(args.duration, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=90.0))
            m = sim.simulate(traj, seed=seed)
            q0 = None
            if "wrong" in start:
                axis = rng.normal(size=3)
                q0 = quat_mul(m.quat[0], quat_from_rotvec(axis / np.linalg.norm(axis) * np.radians(rng.uniform(60, 179))))
            runs = {}
            for c, variant, kw in METHODS:
                runs[c] = coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE_HZ, frame="ENU", variant=variant,
                                          initial_quat=q0, **kw)
            if vqf and q0 is None:
                runs["vqf"] = vqf(m)
            for c, q in runs.items():
                times[c][0].append(reach_time(q, m.quat, args.duration))
                times[c][1].append(settle_time(q, m.quat, args.duration))
        for k, what in enumerate(("reached", "stays")):
            cells = []
            for c in cols:
                t = np.asarray(times[c][k])
                cells.append("—" if t.size == 0 else f"{np.median(t):5.1f} / {np.percentile(t, 90):5.1f} / {t.max():5.1f}")
            print(f"{start if k == 0 else '':30s} {what:7s} " + " ".join(f"{x:>22s}" for x in cells))
    print(f"  (targets: <= 3 s at rest, <= 5 s in motion; {time.time() - t0:.1f} s; coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
