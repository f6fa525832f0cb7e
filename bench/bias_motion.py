"""Gyro bias in motion: continuous motion without rest, a constant bias of random direction and
size up to 5 °/s plus a slow random walk; every figure next to VQF's of the same run.

    python bench/bias_motion.py [--seeds 8] [--first-seed 0] [--duration 60]

Simulator (:func:`coahrs.sim.random_rotation`, up to 90 °/s, 100 Hz, MTi noise), per seed the same
motion with the bias and without it (the bias-free run is the floor no bias estimate can beat).
Two coahrs columns: the defaults (the bias filter's prior ``bias_sigma_init_dps`` 0.5 °/s, VQF's,
for a calibrated sensor, and until the first rest a second filter from the wide prior that takes
over where the data put the bias outside the first's) and the wide prior given by hand
(``bias_sigma_init_dps=2.5``, half the ±5 °/s bound). The defaults were chosen on seeds 0-7;
``--first-seed 8`` gives eight more that no choice was made on.
Printed, median / max over the seeds: the bias error (°/s) after 10, 30 and 60 s (9D), the 60-s one
next to its floor (the true rate known on every sample: the gyro noise and the drift alone); the RMS
attitude error (9D, total) and inclination error (6D) after 30 s, with the bias and without, and
their excess over the bias-free run. Then with rest: 5 s still after 20 s of motion, the bias
error after 3 s at rest. The issue-17 targets: after 30 s within the bias-free error + 0.3° (9D)
and inclination + 0.2° (6D); bias error <= 0.05 °/s after 60 s (9D); within 0.02 °/s after 3 s
at rest. That last figure twice, with the MTi's gyro noise and with a gyro a fifth as noisy
(0.01 °/s/√Hz), each next to its floor, the mean rate over those 3 s of rest with its start known
(MTi noise of 0.05 °/s/√Hz leaves about 0.03 °/s per axis after 3 s, 0.05 °/s in norm: the
target is below it; at 0.01 °/s/√Hz the floor is below it). Last, rest phases in a task: the
simulator's robot tool path (moves ending in pauses of 0.5-2 s, the MTi's bias and a consumer
gyro's of 3-5 °/s), RMS total (9D) and inclination (6D) error.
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
MAX_BIAS_DPS = 5.0
RANDOM_WALK = 1e-4   # rad/s/√s: a slow drift (temperature)
CONSUMER_SIGMA_INIT_DPS = 2.5  # half the bias bound: the prior for a gyro specified at ±5 °/s
MTI_NOISE = sim.SensorModel().gyr_noise_rps_per_sqrthz  # rad/s/√Hz, the simulator's MTi
# The rest figure with the MTi's gyro noise, whose floor is above the 0.02 °/s target, and with a
# gyro a fifth as noisy (the floor then below it); rad/s/√Hz
REST_NOISES = (MTI_NOISE, np.radians(0.01))


def _bias(rng, lo_dps=0.0, hi_dps=MAX_BIAS_DPS):
    """A constant bias of random direction and a size uniform in [lo_dps, hi_dps] °/s (rad/s)."""
    d = rng.normal(size=3)
    return tuple(np.radians(rng.uniform(lo_dps, hi_dps)) * d / np.linalg.norm(d))


def _rate_known_floor(m, traj, noise_rps_per_sqrthz, k):
    """The bias error (°/s) at sample ``k`` of the best estimate from the gyro's own error, the true
    rate known on every sample: per axis the Kalman filter of a random walk (``RANDOM_WALK``) seen
    in white noise (the gyro's), from a prior as wide as the bound. No estimator that must take the
    rate from the attitude (through the accelerometer and magnetometer) does better."""
    y = m.gyr[: k + 1] - traj.gyr[: k + 1]
    dt = 1.0 / RATE_HZ
    r = noise_rps_per_sqrthz ** 2 / dt            # the noise's variance per sample
    q = RANDOM_WALK ** 2 * dt                      # the drift's per sample
    b, p = np.zeros(3), np.radians(MAX_BIAS_DPS) ** 2
    for yi in y:
        p += q
        gain = p / (p + r)
        b += gain * (yi - b)
        p *= 1.0 - gain
    return float(np.degrees(np.linalg.norm(b - m.gyr_bias[k])))


def _vqf(m, sixd=False):
    from vqf import VQF
    c = np.ascontiguousarray
    out = VQF(1.0 / RATE_HZ).updateBatch(c(m.gyr), c(m.acc), None if sixd else c(m.mag))
    q = coahrs.from_convention(out["quat6D" if sixd else "quat9D"], "vqf", frame="ENU")
    return q, out["bias"]


def _rms_after(q, rec, what, after):
    """RMS (deg) of one attitude error (``total`` or ``inclination``) from sample ``after`` on."""
    return float(np.degrees(np.sqrt(np.mean(getattr(attitude_errors(q, rec.quat), what)[after:] ** 2))))


def _coahrs(m, sixd=False, **kw):
    e = coahrs.estimate(m.gyr, m.acc, None if sixd else m.mag, rate_hz=RATE_HZ, frame="ENU", full_output=True, **kw)
    return e.quat, e.gyr_bias


def _coahrs_consumer(m, sixd=False):
    """The prior for a consumer MEMS gyro (zero-rate offset specified at ±5 °/s): σ₀ = 2.5 °/s."""
    return _coahrs(m, sixd, bias_sigma_init_dps=CONSUMER_SIGMA_INIT_DPS)


def _robot_with_pauses(args, methods):
    """Rest phases in a real task: the simulator's robot tool path (the paper's IRB 2400 test: moves
    of up to 20 °/s and 1 m/s, each ending in a pause of 0.5-2 s), with the MTi's bias (1 °/s per
    axis) and with a consumer gyro's (3-5 °/s); RMS errors after 5 s, median / max over the seeds."""
    after = int(5 * RATE_HZ)
    sensors = (("MTi bias", lambda seed: {}),
               ("consumer gyro, bias 3-5 deg/s",
                lambda seed: {"sensor": sim.SensorModel(
                    gyr_bias_rps=_bias(np.random.default_rng([seed, 99]), 3.0, 5.0))}))
    for label, sensor in sensors:
        cells = {n: ([], []) for n in methods}
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            r = sim.make_recording("robot", args.duration, RATE_HZ, frame="ENU", seed=seed, **sensor(seed))
            for n, f in methods.items():
                cells[n][0].append(_rms_after(f(r)[0], r, "total", after))
                cells[n][1].append(_rms_after(f(r, sixd=True)[0], r, "inclination", after))
        print(f"Robot tool path with pauses ({args.duration:g} s, moves up to 20 deg/s, pauses 0.5-2 s, {label}), "
              "RMS after 5 s (deg)")
        for j, name in enumerate(("  9D total", "  6D inclination")):
            print(f"{name:22s} " + " ".join(
                f"{np.median(cells[n][j]):7.3f} / {np.max(cells[n][j]):7.3f}".rjust(18) for n in methods))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--first-seed", type=int, default=0,
                    help="seeds first-seed .. first-seed + seeds - 1 (8 gives the held-out half of 16: the "
                         "defaults were chosen on 0-7)")
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args(argv)
    t0 = time.time()
    methods = {"coahrs": _coahrs, "coahrs s0=2.5": _coahrs_consumer}
    try:
        import vqf  # noqa: F401
        methods["vqf"] = _vqf
    except ImportError:
        print("vqf not installed (pip install vqf): its column is left out", file=sys.stderr)
    rows = {n: [] for n in methods}
    rest_rows = {noise: {n: [] for n in methods} for noise in REST_NOISES}
    floor_rows = {noise: [] for noise in REST_NOISES}
    floor_60 = []
    after = int(30 * RATE_HZ)
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        rng = np.random.default_rng([seed, 17])
        bias = _bias(rng)
        traj = sim.random_rotation(args.duration, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=90.0)
        m = sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=bias, gyr_bias_rw_rps_per_sqrts=RANDOM_WALK))
        free = sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=0.0, gyr_bias_rw_rps_per_sqrts=0.0))
        for n, f in methods.items():
            q9, b9 = f(m)
            q6, _ = f(m, sixd=True)
            f9, _ = f(free)
            f6, _ = f(free, sixd=True)
            be = np.degrees(np.linalg.norm(b9 - m.gyr_bias, axis=1))
            t9, t9f = _rms_after(q9, m, "total", after), _rms_after(f9, free, "total", after)
            i6, i6f = _rms_after(q6, m, "inclination", after), _rms_after(f6, free, "inclination", after)
            idx = [min(int(s * RATE_HZ), len(be) - 1) for s in (10, 30, 60)]
            rows[n].append([*be[idx], t9, t9f, t9 - t9f, i6, i6f, i6 - i6f])
        floor_60.append(_rate_known_floor(m, traj, MTI_NOISE, min(int(60 * RATE_HZ), len(m.gyr) - 1)))
        # with rest: 20 s of motion, then still; the MTi's gyro noise and a quieter one
        still = sim.with_rest(sim.random_rotation(20.0, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=90.0),
                              after_s=10.0)
        k0, k = int(20.1 * RATE_HZ), int(23 * RATE_HZ)   # the rest's start (the last rate before it left out), 3 s in
        for noise in REST_NOISES:
            ms = sim.simulate(still, seed=seed, sensor=sim.SensorModel(
                gyr_bias_rps=bias, gyr_bias_rw_rps_per_sqrts=RANDOM_WALK, gyr_noise_rps_per_sqrthz=noise))
            for n, f in methods.items():
                _, b = f(ms)
                rest_rows[noise][n].append(float(np.degrees(np.linalg.norm(b[k] - ms.gyr_bias[k]))))
            # the floor: the mean rate over those 3 s, knowing when the rest began (no estimator does better)
            floor_rows[noise].append(float(np.degrees(np.linalg.norm(ms.gyr[k0:k].mean(axis=0) - ms.gyr_bias[k]))))
    names = ["bias err 10 s", "bias err 30 s", "bias err 60 s", "9D RMS", "9D bias-free", "9D excess",
             "6D incl RMS", "6D incl bias-free", "6D excess"]
    print(f"Continuous motion ({args.duration:g} s at {RATE_HZ:g} Hz, up to 90 deg/s, MTi noise), bias of random "
          f"direction up to {MAX_BIAS_DPS:g} deg/s plus a random walk of {RANDOM_WALK:g} rad/s/sqrt(s), "
          f"{args.seeds} seeds from {args.first_seed}: median / max; RMS after 30 s (deg), bias error (deg/s)")
    print(f"{'figure':22s} " + " ".join(f"{n:>18s}" for n in methods))
    for j, name in enumerate(names):
        cells = []
        for n in methods:
            v = np.array([r[j] for r in rows[n]])
            cells.append(f"{np.median(v):7.3f} / {v.max():7.3f}")
        print(f"{name:22s} " + " ".join(f"{c:>18s}" for c in cells))
        if name == "bias err 60 s":
            print(f"{'  floor: rate known':22s} " + f"{np.median(floor_60):7.3f} / {np.max(floor_60):7.3f}".rjust(18)
                  + "   (the true rate known on every sample: the gyro noise's and the drift's limit)")
    for noise in REST_NOISES:
        print(f"bias err, 3 s at rest, gyro noise {np.degrees(noise):g} deg/s/sqrt(Hz)" + (" (the MTi's)" if noise == MTI_NOISE else ""))
        print(f"{'  estimate':22s} " + " ".join(
            f"{np.median(rest_rows[noise][n]):7.3f} / {np.max(rest_rows[noise][n]):7.3f}".rjust(18) for n in methods))
        print(f"{'  floor: mean of 3 s':22s} " + f"{np.median(floor_rows[noise]):7.3f} / "
              f"{np.max(floor_rows[noise]):7.3f}".rjust(18)
              + "   (the rate's mean over those 3 s of rest: the gyro noise's and the drift's limit)")
    _robot_with_pauses(args, methods)
    print(f"  (targets: 9D excess <= 0.3, 6D excess <= 0.2, bias err 60 s <= 0.05, at rest <= 0.02; "
          f"{time.time() - t0:.0f} s; coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
