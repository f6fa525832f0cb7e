#!/usr/bin/env python3
"""How the default parameters of paper mode were chosen (one set for all trials).

    python bench/tune_defaults.py [--data ../shared/data/broad] [--evals 160]

Objective: the mean BROAD total RMSE over the trials in ``--data`` (paper mode, ENU), subject to
the paper's robot result on the simulator — every quaternion error component within ±0.0135 (a
margin under the paper's ±0.015) after 2 s on eight robot-like paths (100 Hz, MTi-class white
noise, 0.1 °/s constant gyro bias plus its random walk) — as a penalty. A coarse grid picks the
start, Nelder–Mead in log-parameters refines it. The tuned parameters are ``k_lin``, ``k_sat``
(the same on all axes), ``boundary_layer``, ``mag_weight`` and ``lma_lambda``; ``lma_alpha = 1``
and one LMA iteration as in the paper. The result printed last is what
``core/src/params.c`` ships as ``coahrs_params_default`` (rounded); ``tests/test_observer.py``
checks the robot result on other seeds (100+) than the eight tuned on (0-7).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parent))  # broad_data.py, also when loaded by path
from broad_data import add_data_argument, trial_files  # noqa: E402

import coahrs
from coahrs import sim
from coahrs.io import read_broad
from coahrs.metrics import error_summary

NAMES = ("k_lin", "k_sat", "boundary_layer", "mag_weight", "lma_lambda")
ROBOT_LIMIT = 0.0135
ROBOT_SEEDS = range(8)


def robot_recordings():
    recs = []
    for seed in ROBOT_SEEDS:
        traj = sim.robot_path(90.0, 100.0, frame="NED", seed=seed)
        recs.append(sim.simulate(traj, sensor=sim.SensorModel(gyr_bias_rps=np.radians(0.1)), seed=seed + 10))
    return recs


def robot_error(params, recs) -> float:
    worst = 0.0
    for rec in recs:
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, variant="paper", **params)
        sign = np.sign(np.sum(q * rec.quat, axis=1, keepdims=True))
        worst = max(worst, float(np.abs((q * sign - rec.quat)[200:]).max()))
    return worst


def broad_error(params, trials) -> float:
    totals = []
    for rec in trials:
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="paper", **params)
        totals.append(error_summary(q, rec.reference, rec.mask).total)
    return float(np.mean(totals))


def objective(x, trials, recs):
    params = dict(zip(NAMES, np.exp(x)))
    if not (1e-5 <= params["boundary_layer"] <= 1.0 and params["lma_lambda"] <= 1e3 and params["mag_weight"] <= 100):
        return 99.0
    return broad_error(params, trials) + 500.0 * max(0.0, robot_error(params, recs) - ROBOT_LIMIT)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(ap)
    ap.add_argument("--evals", type=int, default=160, help="Nelder-Mead function evaluations")
    args = ap.parse_args(argv)
    files = trial_files(args.data)
    trials = [read_broad(f) for f in files]
    recs = robot_recordings()

    grid = itertools.product([0.05, 0.1, 0.2], [0.003, 0.006, 0.012], [1e-3], [0.3, 0.8], [0.1, 1.0])
    scored = []
    for values in grid:
        x = np.log(values)
        scored.append((objective(x, trials, recs), values))
        print(f"grid {dict(zip(NAMES, values))}: {scored[-1][0]:.3f}", flush=True)
    scored.sort(key=lambda s: s[0])
    x0 = np.log(scored[0][1])
    res = minimize(objective, x0, args=(trials, recs), method="Nelder-Mead",
                   options={"maxfev": args.evals, "xatol": 0.03, "fatol": 0.003})
    best = dict(zip(NAMES, np.exp(res.x)))
    print("\ntuned:", {k: float(f"{v:.3g}") for k, v in best.items()})
    print(f"mean BROAD total RMSE {broad_error(best, trials):.3f} deg, "
          f"robot worst component {robot_error(best, recs):.4f} (limit {ROBOT_LIMIT})")
    rounded = {k: float(f"{v:.2g}") for k, v in best.items()}
    print("rounded:", rounded)
    print(f"mean BROAD total RMSE {broad_error(rounded, trials):.3f} deg, "
          f"robot worst component {robot_error(rounded, recs):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
