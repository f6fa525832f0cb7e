"""Fast swings: inclination on pendulum-like limb swings, coahrs against VQF in one run.

    python bench/swing_accuracy.py [--seeds 3] [--duration 60]

The simulator's swing (:func:`coahrs.sim.swing`): a segment turning about a fixed horizontal pivot,
the sensor 0.4 m from it (a lower leg from the knee, an arm from the shoulder), 30-80° at 1-1.5 Hz
(peak rates 3.7-13.6 rad/s), MTi noise and gyro bias (:class:`coahrs.sim.SensorModel`), no
magnetometer (6D: the inclination is what the accelerometer handling decides). The centripetal
and tangential accelerations of the lever arm reach several g. Printed: inclination RMS error
(deg) after 5 s per case (mean over the seeds) and the mean over all, for coahrs (extended,
offline) and, where installed, VQF (online, offline), every figure from the same run.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors

RATE_HZ = 100.0
SKIP_S = 5.0
#: (amplitude deg, frequency Hz): from a leisurely swing to a fast kick.
CASES = ((30.0, 1.0), (45.0, 1.5), (60.0, 1.2), (80.0, 1.5))


def methods():
    out = {"coahrs": lambda m: coahrs.estimate(m.gyr, m.acc, None, rate_hz=RATE_HZ, frame="ENU"),
           "coahrs offline": lambda m: coahrs.estimate(m.gyr, m.acc, None, rate_hz=RATE_HZ, frame="ENU",
                                                       variant="offline")}
    try:
        from vqf import VQF, offlineVQF
    except ImportError:
        print("vqf not installed (pip install vqf): its columns are left out", file=sys.stderr)
        return out

    def c(x):
        return np.ascontiguousarray(x, dtype=float)
    out["vqf"] = lambda m: coahrs.from_convention(VQF(1.0 / RATE_HZ).updateBatch(c(m.gyr), c(m.acc))["quat6D"],
                                                  "vqf", frame="ENU")
    out["offline vqf"] = lambda m: coahrs.from_convention(offlineVQF(c(m.gyr), c(m.acc), None, 1.0 / RATE_HZ)["quat6D"],
                                                          "vqf", frame="ENU")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per recording (default 60)")
    args = ap.parse_args(argv)
    t0 = time.time()
    ms = methods()
    print(f"Swings ({args.duration:g} s at {RATE_HZ:g} Hz, sensor 0.4 m from the pivot, 6D, MTi noise and bias, "
          f"{args.seeds} seeds): inclination RMS error (deg) after {SKIP_S:g} s")
    print(f"{'swing':22s} {'peak rad/s':>10s} " + " ".join(f"{n:>15s}" for n in ms))
    allr = {n: [] for n in ms}
    for amp, f in CASES:
        rows = {n: [] for n in ms}
        peak = 0.0
        for seed in range(args.seeds):
            traj = sim.swing(args.duration, RATE_HZ, frame="ENU", seed=seed, amplitude_deg=amp, frequency_hz=f)
            m = sim.simulate(traj, seed=seed)
            peak = max(peak, float(np.max(np.linalg.norm(traj.gyr, axis=1))))
            after = m.t_s >= SKIP_S
            for n, fn in ms.items():
                e = attitude_errors(fn(m), m.quat).inclination[after]
                rows[n].append(float(np.degrees(np.sqrt(np.mean(e ** 2)))))
        for n in ms:
            allr[n] += rows[n]
        print(f"{f'{amp:g} deg at {f:g} Hz':22s} {peak:10.1f} " + " ".join(f"{np.mean(rows[n]):15.2f}" for n in ms))
    print(f"{'mean':22s} {'':10s} " + " ".join(f"{np.mean(allr[n]):15.2f}" for n in ms))
    print(f"({time.time() - t0:.1f} s; coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
