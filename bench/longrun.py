#!/usr/bin/env python3
"""Long run: 10⁸ samples of simulated motion through one observer, in chunks, state carried on.

    python bench/longrun.py [--samples N] [--variant paper|extended|both] [--chunk C] [--seed S]
                            [--frame NED|ENU] [--dtype float64|float32] [--json out.json]

The motion is analytic, generated chunk by chunk from the sample index (nothing of the whole run
is held in memory): ``q(t) = q0 ⊗ exp(φ1 x) ⊗ exp(φ2 y) ⊗ exp(φ3 z)`` with each angle rate
``φ̇_i`` a sum of three sinusoids (0.05–1 Hz, random phases and weights, ‖ω‖ ≤ 100 °/s: the
motion of :func:`coahrs.sim.random_rotation`), which never repeats exactly (incommensurate
frequencies). The gyroscope reads the zero-order-hold rate between consecutive true attitudes
(the simulator's convention, so a noise-free integration reproduces the truth to round-off) plus
a constant bias (0.5, −0.8, 0.3 °/s) and MTi white noise (0.05 °/s/√Hz); the accelerometer the
specific force of gravity (no translation) plus MTi noise (0.002 m/s²/√Hz); the magnetometer a
0.5 G field at 60° dip plus 10⁻³ relative noise; 100 Hz, so 10⁸ samples are 11.6 days. The noise
of chunk k comes from ``SeedSequence([seed, k])``: a run is reproducible for one ``--chunk``.

Each variant (both by default, on the same chunks) runs through :meth:`coahrs.Observer.process`
on chunks of ``--chunk`` samples (default 10⁶), continuing the state. Printed per variant:

- per decade of the sample number (1–9, 10–99, …): max and RMS of the total, heading and
  inclination errors against the truth (BROAD definitions, :func:`coahrs.attitude_errors`), deg;
- the norm drift, max |‖q‖ − 1| over every output sample (the target is ≤ 1e-12: PASS/FAIL);
- the gyro-bias estimate at the end against the true bias (extended; paper has none);
- wall time of the whole run, and the observer's own time in ns/sample (``process`` only).

Exit status 1 when the norm drift exceeds 1e-12 (1e-6 with ``--dtype float32``), 0 otherwise.
tests/test_longrun.py runs the same code on 10⁶ samples; docs/robustness.md has the figures of a
full run (about 10 minutes on two shared cores).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

import coahrs
from coahrs.metrics import attitude_errors
from coahrs.quaternion import quat_conj, quat_mul, quat_rotate, quat_to_rotvec

RATE_HZ = 100.0
DEG = math.pi / 180.0
GYR_BIAS_DPS = (0.5, -0.8, 0.3)
GYR_NOISE = 0.05 * DEG * math.sqrt(RATE_HZ)   # rad/s per sample (MTi density at 100 Hz)
ACC_NOISE = 0.002 * math.sqrt(RATE_HZ)        # m/s² per sample
MAG_NOISE_REL = 1e-3
GRAVITY = 9.81
FIELD_NORM = 0.5
DIP_DEG = 60.0
NORM_TARGET = 1e-12
NORM_TARGET_FLOAT32 = 1e-6


def norm_target(dtype) -> float:
    """Largest allowed | ||q|| - 1 | for the core's precision."""
    return NORM_TARGET_FLOAT32 if np.dtype(dtype) == np.float32 else NORM_TARGET
MAX_RATE_DPS = 100.0
N_SINES = 3
FREQ_HZ = (0.05, 1.0)


class Motion:
    """Analytic smooth rotation, evaluated at any sample indices (see the module docstring)."""

    def __init__(self, seed: int, frame: str = "NED"):
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0A]))
        q0 = rng.standard_normal(4)
        self.q0 = q0 / np.linalg.norm(q0)
        weights = rng.uniform(0.2, 1.0, (3, N_SINES))
        # |φ̇_i| ≤ max/√5 bounds ‖ω‖ by max for the x-y-z chain (coahrs.sim._chain_rate_bound).
        self.amp = weights / weights.sum(axis=1, keepdims=True) * (MAX_RATE_DPS * DEG / math.sqrt(5.0))
        self.w = 2.0 * math.pi * rng.uniform(FREQ_HZ[0], FREQ_HZ[1], (3, N_SINES))
        self.phase = rng.uniform(0.0, 2.0 * math.pi, (3, N_SINES))
        self.frame = frame
        if frame == "NED":
            self.g_n = np.array([0.0, 0.0, GRAVITY])
            self.m_n = FIELD_NORM * np.array([math.cos(DIP_DEG * DEG), 0.0, math.sin(DIP_DEG * DEG)])
        else:
            self.g_n = np.array([0.0, 0.0, -GRAVITY])
            self.m_n = FIELD_NORM * np.array([0.0, math.cos(DIP_DEG * DEG), -math.sin(DIP_DEG * DEG)])

    def quat(self, idx: np.ndarray) -> np.ndarray:
        """True attitude (sensor → earth) at sample indices ``idx`` (t = idx / rate)."""
        t = idx.astype(np.float64) / RATE_HZ
        # φ = Σ (a/w)(cos p − cos(w t + p)), φ(0) = 0. w·t reaches 6·10⁶ rad at 10⁸ samples:
        # its rounding (~10⁻⁹ rad) is far below the sensor noise.
        arg = t[:, None, None] * self.w[None] + self.phase[None]
        phi = (self.amp / self.w * (np.cos(self.phase)[None] - np.cos(arg))).sum(-1)
        half = 0.5 * phi
        n = t.shape[0]
        q = np.zeros((n, 4))
        q[:, 0] = 1.0
        for k in range(3):
            qk = np.zeros((n, 4))
            qk[:, 0] = np.cos(half[:, k])
            qk[:, 1 + k] = np.sin(half[:, k])
            q = quat_mul(q, qk)
        q = quat_mul(self.q0, q)
        return q / np.linalg.norm(q, axis=1, keepdims=True)


def chunk(motion: Motion, start: int, n: int, seed: int, k: int):
    """Samples ``start … start+n−1``: (truth quat, gyr, acc, mag, true gyro bias)."""
    q = motion.quat(np.arange(start - 1, start + n, dtype=np.int64))
    # Sign continuity is not needed: the rate below takes the shorter way either sign.
    dq = quat_mul(quat_conj(q[:-1]), q[1:])
    dq *= np.where(dq[:, :1] < 0.0, -1.0, 1.0)
    gyr_true = quat_to_rotvec(dq) * RATE_HZ
    q = q[1:]
    rng = np.random.default_rng(np.random.SeedSequence([seed, k]))
    bias = np.array(GYR_BIAS_DPS) * DEG
    q_inv = quat_conj(q)
    gyr = gyr_true + bias + GYR_NOISE * rng.standard_normal((n, 3))
    acc = quat_rotate(q_inv, np.broadcast_to(-motion.g_n, (n, 3))) + ACC_NOISE * rng.standard_normal((n, 3))
    mag = quat_rotate(q_inv, np.broadcast_to(motion.m_n, (n, 3)))
    mag += (MAG_NOISE_REL * FIELD_NORM) * rng.standard_normal((n, 3))
    return q, gyr, acc, mag, bias


class Stats:
    """Error statistics per decade of the sample number, and the norm drift."""

    def __init__(self):
        self.decades: dict[int, dict] = {}
        self.norm_dev = 0.0
        self.observer_s = 0.0

    def add(self, first_sample_number: int, quat: np.ndarray, truth: np.ndarray):
        quat = np.asarray(quat, dtype=np.float64)
        self.norm_dev = max(self.norm_dev, float(np.max(np.abs(np.sqrt(np.sum(quat * quat, axis=1)) - 1.0))))
        e = attitude_errors(quat, truth)
        num = first_sample_number + np.arange(quat.shape[0], dtype=np.int64)  # 1-based sample numbers
        dec = np.floor(np.log10(num)).astype(int)
        # log10 of an exact power of ten can round below it: fix the boundaries.
        dec = np.where(10 ** (dec + 1) <= num, dec + 1, dec)
        dec = np.where(10**dec > num, dec - 1, dec)
        for d in np.unique(dec):
            sel = dec == d
            s = self.decades.setdefault(int(d), {"n": 0, "sum2": np.zeros(3), "max": np.zeros(3)})
            comps = np.stack([e.total[sel], e.heading[sel], e.inclination[sel]])
            s["n"] += int(sel.sum())
            s["sum2"] += np.sum(comps**2, axis=1)
            s["max"] = np.maximum(s["max"], comps.max(axis=1))

    def table(self) -> list[dict]:
        rows = []
        for d in sorted(self.decades):
            s = self.decades[d]
            rms = np.degrees(np.sqrt(s["sum2"] / s["n"]))
            mx = np.degrees(s["max"])
            rows.append({"decade": d, "first": 10**d, "last": 10 ** (d + 1) - 1, "n": s["n"],
                         "max_total": mx[0], "max_heading": mx[1], "max_inclination": mx[2],
                         "rms_total": rms[0], "rms_heading": rms[1], "rms_inclination": rms[2]})
        return rows


def run(samples: int, variants=("paper", "extended"), chunk_size: int = 1_000_000, seed: int = 0,
        frame: str = "NED", progress=None, dtype=np.float64) -> dict:
    """Run ``variants`` over ``samples`` samples; returns the statistics (see the module docstring)."""
    motion = Motion(seed, frame)
    observers = {v: coahrs.Observer(RATE_HZ, frame=frame, variant=v, dtype=dtype) for v in variants}
    stats = {v: Stats() for v in variants}
    t0 = time.perf_counter()
    start = 0
    k = 0
    bias = None
    while start < samples:
        n = min(chunk_size, samples - start)
        q_true, gyr, acc, mag, bias = chunk(motion, start, n, seed, k)
        for v in variants:
            t1 = time.perf_counter()
            q = observers[v].process(gyr, acc, mag)
            stats[v].observer_s += time.perf_counter() - t1
            stats[v].add(start + 1, q, q_true)
        start += n
        k += 1
        if progress is not None:
            progress(start, time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    out = {"samples": samples, "chunk": chunk_size, "seed": seed, "frame": frame, "rate_hz": RATE_HZ,
           "dtype": np.dtype(dtype).name,
           "wall_s": wall, "true_bias_dps": list(GYR_BIAS_DPS), "variants": {}}
    for v in variants:
        est = np.degrees(observers[v].gyr_bias)
        out["variants"][v] = {
            "decades": stats[v].table(),
            "norm_dev": stats[v].norm_dev,
            "bias_dps": est.tolist(),
            "bias_error_dps": float(np.linalg.norm(est - np.array(GYR_BIAS_DPS))),
            "observer_s": stats[v].observer_s,
            "ns_per_sample": 1e9 * stats[v].observer_s / samples,
        }
    return out


def report(res: dict) -> str:
    lines = [f"coahrs long run: {res['samples']:.3g} samples at {res['rate_hz']:g} Hz "
             f"({res['samples'] / res['rate_hz'] / 86400:.2f} days), chunks of {res['chunk']:.3g}, "
             f"seed {res['seed']}, {res['frame']}, {res.get('dtype', 'float64')}"]
    for v, r in res["variants"].items():
        lines.append("")
        lines.append(f"[{v}]")
        lines.append(f"{'samples':>22} {'max total':>10} {'max head':>9} {'max incl':>9} "
                     f"{'RMS total':>10} {'RMS head':>9} {'RMS incl':>9}   (deg)")
        for row in r["decades"]:
            span = f"{row['first']:.0e}-{row['last'] + 1:.0e}" if row["decade"] > 0 else "1-9"
            lines.append(f"{span:>22} {row['max_total']:10.3f} {row['max_heading']:9.3f} "
                         f"{row['max_inclination']:9.3f} {row['rms_total']:10.3f} {row['rms_heading']:9.3f} "
                         f"{row['rms_inclination']:9.3f}")
        target = norm_target(res.get("dtype", "float64"))
        ok = r["norm_dev"] <= target
        lines.append(f"norm drift max | |q| - 1 | = {r['norm_dev']:.3e}  (target <= {target:g}: "
                     f"{'PASS' if ok else 'FAIL'})")
        b = ", ".join(f"{x:+.4f}" for x in r["bias_dps"])
        tb = ", ".join(f"{x:+.4f}" for x in res["true_bias_dps"])
        lines.append(f"gyro bias at the end [{b}] deg/s, true [{tb}] deg/s, |error| {r['bias_error_dps']:.4f} deg/s")
        lines.append(f"observer time {r['observer_s']:.1f} s = {r['ns_per_sample']:.1f} ns/sample")
    lines.append("")
    lines.append(f"wall time {res['wall_s']:.1f} s (generation, the variants, statistics)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=float, default=1e8, help="number of samples (default 1e8)")
    ap.add_argument("--variant", choices=("paper", "extended", "both"), default="both")
    ap.add_argument("--chunk", type=float, default=1e6, help="samples per process() call (default 1e6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame", choices=("NED", "ENU"), default="NED")
    ap.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                    help="precision of the core (float32: the single-precision build; target 1e-6)")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = ap.parse_args(argv)
    samples = int(args.samples)
    chunk_size = int(args.chunk)
    if samples < 1 or chunk_size < 1:
        ap.error("--samples and --chunk must be at least 1")
    variants = ("paper", "extended") if args.variant == "both" else (args.variant,)
    last = [0.0]

    def progress(done, elapsed):
        if not args.quiet and elapsed - last[0] >= 30.0:
            last[0] = elapsed
            print(f"  {done:.3g} / {samples:.3g} samples, {elapsed:.0f} s", file=sys.stderr, flush=True)

    res = run(samples, variants, chunk_size, args.seed, args.frame, progress, np.dtype(args.dtype))
    print(report(res))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)
    target = norm_target(args.dtype)
    return 0 if all(r["norm_dev"] <= target for r in res["variants"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
