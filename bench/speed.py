#!/usr/bin/env python3
"""Speed, measured side by side: coahrs against vqf and imufusion, one run, same data.

    python bench/speed.py [--data ../shared/data/broad] [--trial NAME] [--samples N] [--repeats R]
                          [--json out.json] [--no-flops] [--no-accuracy]

One BROAD trial (``--trial``, default 09: rests, slow and fast rotation) is tiled to ``--samples``
(default 10⁷) samples and every method runs on it, each call timed end to end (input checks,
output allocation and the loop; the median of ``--repeats`` calls, default 5, after one untimed
warm-up call on a short slice):

batch (one call over the whole array)
    coahrs ``estimate`` paper and extended (N samples), offline (N/10, for information: three
    passes), VQF ``VQF.updateBatch`` (N), ``offlineVQF`` (N/10), and imufusion, which has no
    batch call: the per-sample Python loop of bench/broad_accuracy.py (``update`` then
    ``get_quaternion`` into an array; on ``--stream-samples``, default 2·10⁵, it is slow).
streaming (a Python loop, one call per sample, ``--stream-samples``)
    ``coahrs.Observer.update`` (paper, extended) against imufusion's ``Ahrs.update`` (and, for
    information, ``Ahrs.update`` + ``get_quaternion``, which together return what
    ``Observer.update`` returns).
threads
    ``coahrs.estimate_many`` on 4 recordings (``--threads-samples`` in all, default 2·10⁶):
    2 threads against 1.
float32
    ``estimate(..., dtype=numpy.float32)``, the single-precision build of the core, on
    ``--float32-samples`` (default N/5) of float32 input; and its accuracy against float64 on
    every trial of ``--data``: total RMSE (BROAD definition, ``movement`` samples) per trial in
    both precisions and the mean difference.
floor
    the operations of one update counted by a counting build of the core (bench/flop_count.cpp,
    compiled here with the C++ compiler, run on the trial), this machine's scalar costs
    (bench/flop_peak.c) and the floor they give, next to the measured ns/sample.

Targets, printed with PASS/FAIL: coahrs paper at least 4× faster than VQF.updateBatch, extended at
least 2× faster; Observer.update faster than imufusion's Ahrs.update (both variants); two threads
at least 1.8× one thread (both variants); float32 mean total-RMSE difference at most 0.01° (paper,
extended). Exit status 0 whatever they say. Times are wall-clock: on a shared machine other work
slows a method down while it runs (the load average is printed before and after; rerun when quiet).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # broad_data.py, also when loaded by path
from broad_data import add_data_argument, trial_file, trial_files  # noqa: E402

import coahrs
from coahrs.io import read_broad
from coahrs.metrics import error_summary

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEFAULT_TRIAL = "09_undisturbed_fast_rotation_with_breaks_B"
GRAVITY = 9.80665
FRAME = "ENU"  # BROAD's reference frame

#: name, minimum speed-up over the peer (peer ns / coahrs ns)
BATCH_TARGETS = (("coahrs paper", "VQF.updateBatch", 4.0), ("coahrs extended", "VQF.updateBatch", 2.0))
THREADS_TARGET = 1.8
FLOAT32_RMSE_TOL_DEG = 0.01
#: Operation columns of bench/flop_count.cpp, in order.
OPS = ("add", "mul", "div", "sqrt", "neg", "cmp", "abs", "exp", "tan", "atan2", "sin", "cos", "asin")
FLOPS = ("add", "mul", "div", "sqrt")
CALLS = ("exp", "tan", "atan2", "sin", "cos", "asin")


# ------------------------------------------------------------------------------------------------
# Data and timing
# ------------------------------------------------------------------------------------------------


def tiled(rec, n: int, dtype=np.float64):
    """gyr, acc, mag of ``rec`` repeated to exactly ``n`` samples, C-contiguous."""
    reps = -(-n // len(rec))
    return tuple(np.ascontiguousarray(np.tile(x, (reps, 1))[:n], dtype=dtype) for x in (rec.gyr, rec.acc, rec.mag))


def time_calls(fn, repeats: int, warmup=None) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of ``repeats`` calls of ``fn`` (each result dropped before the next call).

    CPU is the process's (all threads): on a busy machine it stays near the cost of the work while
    the wall-clock time also counts the time other processes had the core.
    """
    if warmup is not None:
        warmup()
    times = []
    for _ in range(repeats):
        gc.collect()
        c0 = time.process_time()
        t0 = time.perf_counter()
        out = fn()
        t1 = time.perf_counter()
        times.append((t1 - t0, time.process_time() - c0))
        del out
    return times


def time_interleaved(calls: dict, repeats: int) -> dict[str, list[tuple[float, float]]]:
    """``time_calls`` for several methods at once: name -> (fn, warmup or None) in, name -> times out.

    Each repetition calls every method once, in turn, so that a slow spell of the machine (another
    process, a frequency change of the virtual CPU) falls on all of them alike instead of on
    whichever method happened to run then: the ratios between methods are what is compared.
    """
    for fn, warm in calls.values():
        if warm is not None:
            warm()
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, (fn, _warm) in calls.items():
            times[name].extend(time_calls(fn, 1))
    return times


def summary(times: list[tuple[float, float]], n: int) -> dict:
    wall = [t[0] for t in times]
    cpu = [t[1] for t in times]
    med = statistics.median(wall)
    cpu_med = statistics.median(cpu)
    return {"samples": n, "repeats": len(times), "median_s": med, "min_s": min(wall),
            "ns_per_sample": med / n * 1e9, "samples_per_s": n / med, "cpu_median_s": cpu_med,
            "cpu_ns_per_sample": cpu_med / n * 1e9, "times_s": wall, "cpu_times_s": cpu}


def fmt_rate(x: float) -> str:
    return f"{x / 1e6:8.2f} M/s" if x >= 1e6 else f"{x / 1e3:8.1f} k/s"


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def version(pkg: str) -> str | None:
    try:
        from importlib.metadata import version as v

        return v(pkg)
    except Exception:  # noqa: BLE001
        return None


# ------------------------------------------------------------------------------------------------
# Methods
# ------------------------------------------------------------------------------------------------


def batch_methods(g, a, m, rate, have_vqf: bool, go, ao, mo):
    """name -> (callable, samples) for the batch methods (the offline ones on go, ao, mo)."""
    n_offline = len(go)
    methods = {
        "coahrs paper": (lambda: coahrs.estimate(g, a, m, rate_hz=rate, frame=FRAME, variant="paper"), len(g)),
        "coahrs extended": (lambda: coahrs.estimate(g, a, m, rate_hz=rate, frame=FRAME, variant="extended"), len(g)),
        "coahrs offline": (lambda: coahrs.estimate(go, ao, mo, rate_hz=rate, frame=FRAME, variant="offline"),
                           n_offline),
    }
    if have_vqf:
        from vqf import VQF, offlineVQF

        methods["VQF.updateBatch"] = (lambda: VQF(1.0 / rate).updateBatch(g, a, m), len(g))
        methods["offlineVQF"] = (lambda: offlineVQF(go, ao, mo, 1.0 / rate), n_offline)
    return methods


def imufusion_loop(gyr_dps, acc_g, mag, rate):
    """bench/broad_accuracy.py's imufusion run: update, then the quaternion into an array."""
    import imufusion

    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(settings)
    out = np.empty((len(gyr_dps), 4))
    for i in range(len(gyr_dps)):
        ahrs.update(gyr_dps[i], acc_g[i], mag[i])
        out[i] = ahrs.get_quaternion()
    return out


def stream_coahrs(rows, rate, variant):
    obs = coahrs.Observer(rate, frame=FRAME, variant=variant)
    update = obs.update
    for g, a, m in rows:
        update(g, a, m)


def stream_imufusion(rows, rate, with_quaternion=False):
    import imufusion

    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(settings)
    update = ahrs.update
    if with_quaternion:
        get = ahrs.get_quaternion
        for g, a, m in rows:
            update(g, a, m)
            get()
    else:
        for g, a, m in rows:
            update(g, a, m)


#: Recordings of the threads test, for the worker processes (inherited through fork).
_PROC_RECS: list = []


def _proc_estimate(args):
    """One recording in a worker process (the ceiling test); a checksum, not the arrays, comes back."""
    i, variant = args
    g, a, m, rate = _PROC_RECS[i]
    return float(coahrs.estimate(g, a, m, rate_hz=rate, frame=FRAME, variant=variant)[-1, 0])


def process_ceiling(recs, variant: str, repeats: int):
    """Wall seconds of the recordings in 2 worker processes (fork), or None where fork is missing.

    Independent processes share nothing, no GIL: their speed-up over one is what the machine
    offers two workers at the moment (1.0 when another program holds the second core).
    """
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():
        return None
    _PROC_RECS[:] = recs
    with mp.get_context("fork").Pool(2) as pool:
        jobs = [(i, variant) for i in range(len(recs))]
        pool.map(_proc_estimate, jobs, chunksize=1)  # warm-up
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            pool.map(_proc_estimate, jobs, chunksize=1)
            times.append(time.perf_counter() - t0)
    _PROC_RECS.clear()
    return statistics.median(times)


# ------------------------------------------------------------------------------------------------
# Operation counts and the floor
# ------------------------------------------------------------------------------------------------


def build_tools(workdir: Path) -> tuple[Path | None, Path | None, str]:
    """Compile the counting build and the peak microbenchmark; (count exe, peak exe, message)."""
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cxx or not cc:
        return None, None, "no C/C++ compiler found (set CC and CXX)"
    count_exe, peak_exe = workdir / "flop_count", workdir / "flop_peak"
    cmds = [
        [cxx, "-std=c++17", "-O0", "-finstrument-functions", "-no-pie", f"-I{ROOT / 'core' / 'include'}",
         str(HERE / "flop_count.cpp"), "-o", str(count_exe)],
        [cc, "-std=c99", "-O2", "-fno-tree-vectorize", "-fno-tree-slp-vectorize", str(HERE / "flop_peak.c"),
         "-lm", "-o", str(peak_exe)],
    ]
    for cmd in cmds:
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            return None, None, f"{' '.join(cmd)} failed:\n{r.stderr[-2000:]}"
    return count_exe, peak_exe, ""


def function_names(exe: Path) -> dict[int, str]:
    """Start address -> function name, from nm (C++ names without their argument lists)."""
    nm = shutil.which("nm")
    if nm is None:
        return {}
    r = subprocess.run([nm, "-C", "--defined-only", str(exe)], capture_output=True, text=True)
    names = {}
    for line in r.stdout.splitlines():
        parts = line.split(" ", 2)
        if len(parts) == 3 and parts[1] in "tTwW":
            names[int(parts[0], 16)] = parts[2].split("(", 1)[0]
    return names


#: Small helpers folded into their caller's own line in the step table (they are inlined in the
#: real build, and called from every step).
HELPERS = ("coahrs_quat_", "coahrs_vec_", "coahrs_mat3_", "clamp", "saturation", "all_finite3", "mount",
           "is_identity3")


def count_ops(exe: Path, data_file: Path, n: int, rate: float, variant: str) -> dict:
    """Run the counting build; per-sample totals and the steps (direct callees of update_<variant>)."""
    r = subprocess.run([str(exe), str(data_file), repr(rate), "1", "1" if variant == "extended" else "0"],
                       capture_output=True, text=True, check=True)
    names = function_names(exe)
    nodes = {}
    quat_last = None
    for line in r.stdout.splitlines():
        f = line.split()
        if f and f[0] == "quat_last":
            quat_last = [float(x) for x in f[1:5]]
        if f and f[0] == "node":
            nid, parent, addr, calls = int(f[1]), int(f[2]), int(f[3], 16), int(f[4])
            nodes[nid] = {"parent": parent, "name": names.get(addr, hex(addr)), "calls": calls,
                          "self": dict(zip(OPS, map(int, f[5:])))}
    kids: dict[int, list[int]] = {}
    for nid, nd in nodes.items():
        kids.setdefault(nd["parent"], []).append(nid)

    def inclusive(nid):
        tot = dict(nodes[nid]["self"])
        for k in kids.get(nid, []):
            for op, v in inclusive(k).items():
                tot[op] += v
        return tot

    total = {op: 0 for op in OPS}
    for k in kids.get(0, []):
        for op, v in inclusive(k).items():
            total[op] += v
    update = next((nid for nid, nd in nodes.items() if nd["name"] in (f"coahrs_update_{variant}", f"update_{variant}")),
                  None)
    steps = []
    if update is not None:
        body = dict(nodes[update]["self"])
        for k in kids.get(update, []):
            name = nodes[k]["name"]
            inc = inclusive(k)
            if name.startswith(HELPERS):
                for op, v in inc.items():
                    body[op] += v
            else:
                steps.append({"step": name, "calls_per_sample": nodes[k]["calls"] / n,
                              **{op: v / n for op, v in inc.items()}})
        steps.append({"step": f"{nodes[update]['name']} itself (+ inline helpers)", "calls_per_sample": 1.0,
                      **{op: v / n for op, v in body.items()}})
        # whatever lies outside coahrs_update_<variant> (coahrs_observer_update's dispatch)
        rest = {op: total[op] - sum(s[op] * n for s in steps) for op in OPS}
        if any(rest.values()):
            steps.append({"step": "outside", "calls_per_sample": 1.0, **{op: v / n for op, v in rest.items()}})
    per_sample = {op: v / n for op, v in total.items()}
    per_sample["flops"] = sum(per_sample[op] for op in FLOPS)
    per_sample["calls"] = sum(per_sample[op] for op in CALLS)
    return {"samples": n, "per_sample": per_sample, "steps": steps, "quat_last": quat_last}


def peak_costs(exe: Path) -> dict:
    r = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    out = {}
    for line in r.stdout.splitlines():
        name, thr, lat = line.split()
        out[name] = {"throughput_ns": float(thr), "latency_ns": float(lat)}
    return out


def floor_ns(ps: dict, peak: dict) -> dict:
    """Rough floors of one update (ns): throughput-bound and latency-bound, from the counts.

    throughput: the adders/multipliers and the divider (div and sqrt share it) work in parallel,
    the libm calls add up: max(arith, divider) + calls. latency: every operation waits for the one
    before (a strict chain; the real critical path is shorter, so this is an upper reference).
    """
    arith = (ps["add"] + ps["mul"]) * peak["addmul"]["throughput_ns"]
    divider = ps["div"] * peak["div"]["throughput_ns"] + ps["sqrt"] * peak["sqrt"]["throughput_ns"]
    calls = sum(ps[c] * peak[c]["throughput_ns"] for c in CALLS)
    calls_lat = sum(ps[c] * peak[c]["latency_ns"] for c in CALLS)
    chain = ((ps["add"] + ps["mul"]) * peak["addmul"]["latency_ns"] + ps["div"] * peak["div"]["latency_ns"]
             + ps["sqrt"] * peak["sqrt"]["latency_ns"] + calls_lat)
    return {"throughput_floor_ns": max(arith, divider) + calls, "arith_ns": arith, "divider_ns": divider,
            "calls_ns": calls, "serial_chain_ns": chain}


# ------------------------------------------------------------------------------------------------
# Main
# ------------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_data_argument(ap)
    ap.add_argument("--trial", default=DEFAULT_TRIAL, help=f"trial to tile (file stem; default {DEFAULT_TRIAL})")
    ap.add_argument("--samples", type=int, default=10_000_000, help="samples of the batch runs (default 1e7)")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per method; the median is reported")
    ap.add_argument("--stream-samples", type=int, default=200_000,
                    help="samples of the per-sample Python loops (default 2e5)")
    ap.add_argument("--offline-samples", type=int, default=None, help="samples of the offline methods (default N/10)")
    ap.add_argument("--float32-samples", type=int, default=None, help="samples of the float32 runs (default N/5)")
    ap.add_argument("--threads-samples", type=int, default=2_000_000,
                    help="samples in all of the 4 recordings of the threads test (default 2e6)")
    ap.add_argument("--no-flops", action="store_true", help="skip the operation counts and the floor")
    ap.add_argument("--no-accuracy", action="store_true", help="skip the float32 accuracy on every trial")
    ap.add_argument("--json", type=Path, help="write all results to this JSON file")
    args = ap.parse_args(argv)
    for name in ("samples", "repeats", "stream_samples", "threads_samples"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1")
    n = args.samples
    n_off = args.offline_samples or max(1, n // 10)
    n_f32 = args.float32_samples or max(1, n // 5)
    n_stream = args.stream_samples
    R = args.repeats

    path = trial_file(args.data, args.trial)
    have_vqf = version("vqf") is not None
    have_imufusion = version("imufusion") is not None
    t_start = time.perf_counter()
    rec = read_broad(path)
    rate = float(rec.rate_hz)
    # One tiling for everything; each part takes its leading rows (C-contiguous views).
    G, A, M = tiled(rec, max(n, n_off, n_f32, n_stream, args.threads_samples))
    g, a, m = G[:n], A[:n], M[:n]
    res: dict = {
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "coahrs": coahrs.__version__, "vqf": version("vqf"),
                    "imufusion": version("imufusion"), "load_average_before": load_average()},
        "data": {"trial": args.trial, "rate_hz": rate, "trial_samples": len(rec), "samples": n,
                 "offline_samples": n_off, "float32_samples": n_f32, "stream_samples": n_stream,
                 "threads_samples": args.threads_samples, "repeats": R},
    }
    mc = res["machine"]
    print(f"coahrs {mc['coahrs']}, vqf {mc['vqf']}, imufusion {mc['imufusion']}, numpy {mc['numpy']}, "
          f"Python {mc['python']}")
    print(f"{mc['cpu']}, {mc['cores']} cores; load average {mc['load_average_before']}")
    print(f"data: {args.trial} ({len(rec)} samples at {rate:.1f} Hz) tiled to {n} samples; "
          f"median of {R} calls each\n")
    if not have_vqf:
        print("vqf not installed: its rows are skipped (pip install vqf)", file=sys.stderr)
    if not have_imufusion:
        print("imufusion not installed: its rows are skipped (pip install imufusion)", file=sys.stderr)

    # -- batch ---------------------------------------------------------------------------------
    calls, sizes = {}, {}
    short = slice(0, min(n, 20_000))
    warms = batch_methods(g[short], a[short], m[short], rate, have_vqf, g[short], a[short], m[short])
    for name, (fn, ns) in batch_methods(g, a, m, rate, have_vqf, G[:n_off], A[:n_off], M[:n_off]).items():
        calls[name], sizes[name] = (fn, warms[name][0]), ns
    g32, a32, m32 = (x[:n_f32].astype(np.float32) for x in (G, A, M))
    for variant in ("paper", "extended"):
        def run32(v=variant):
            return coahrs.estimate(g32, a32, m32, rate_hz=rate, frame=FRAME, variant=v, dtype=np.float32)

        def warm32(v=variant):
            return coahrs.estimate(g32[:20_000], a32[:20_000], m32[:20_000], rate_hz=rate, frame=FRAME, variant=v,
                                   dtype=np.float32)

        calls[f"coahrs {variant} float32"], sizes[f"coahrs {variant} float32"] = (run32, warm32), n_f32
    gs, as_, ms = G[:n_stream], A[:n_stream], M[:n_stream]
    rows = list(zip(gs, as_, ms))
    if have_imufusion:
        gd, ag = np.degrees(gs), as_ / GRAVITY
        calls["imufusion loop"] = (lambda: imufusion_loop(gd, ag, ms, rate),
                                   lambda: imufusion_loop(gd[:2000], ag[:2000], ms[:2000], rate))
        sizes["imufusion loop"] = n_stream
        rows_imu = list(zip(gd, ag, ms))
    batch = {name: summary(t, sizes[name]) for name, t in time_interleaved(calls, R).items()}
    del g32, a32, m32, calls
    res["batch"] = batch

    # -- streaming -----------------------------------------------------------------------------
    calls = {}
    for variant in ("paper", "extended"):
        calls[f"coahrs Observer.update {variant}"] = (lambda v=variant: stream_coahrs(rows, rate, v),
                                                      lambda v=variant: stream_coahrs(rows[:2000], rate, v))
    if have_imufusion:
        calls["imufusion Ahrs.update"] = (lambda: stream_imufusion(rows_imu, rate),
                                          lambda: stream_imufusion(rows_imu[:2000], rate))
        calls["imufusion Ahrs.update + get_quaternion"] = (lambda: stream_imufusion(rows_imu, rate, True), None)
    stream = {name: summary(t, n_stream) for name, t in time_interleaved(calls, R).items()}
    del calls
    res["streaming"] = stream
    del rows

    def table(title, rows_: dict, peers: list[str]):
        print(title)
        head = f"  {'method':40s} {'samples':>9s} {'ns/sample':>10s} {'samples/s':>12s} {'cpu ns':>8s}"
        head += "".join(f"  {'vs ' + p[:14]:>17s}" for p in peers)
        print(head)
        for name, r in rows_.items():
            line = (f"  {name:40s} {r['samples']:9d} {r['ns_per_sample']:10.1f} {fmt_rate(r['samples_per_s']):>12s} "
                    f"{r['cpu_ns_per_sample']:8.1f}")
            for p in peers:
                pr = batch.get(p) or stream.get(p)
                line += f"  {pr['ns_per_sample'] / r['ns_per_sample']:16.2f}x" if pr and p != name else f"  {'':17s}"
            print(line)
        print()

    peers = [p for p in ("VQF.updateBatch", "offlineVQF", "imufusion loop") if p in batch]
    table("batch (one call over the whole array; ratio = peer ns / this ns, > 1: this is faster)", batch, peers)
    speedups = {}
    for name, r in batch.items():
        speedups[name] = {p: batch[p]["ns_per_sample"] / r["ns_per_sample"] for p in peers if p != name}
    res["batch_speedup"] = speedups
    speers = [p for p in ("imufusion Ahrs.update", "imufusion Ahrs.update + get_quaternion") if p in stream]
    table("streaming (Python loop, one call per sample)", stream, speers)

    # -- threads -------------------------------------------------------------------------------
    k = 4
    nt = max(k, args.threads_samples) // k
    # Consecutive slices of the tiled data, each its own recording, all of the same length.
    recs = [(G[i * nt:(i + 1) * nt], A[i * nt:(i + 1) * nt], M[i * nt:(i + 1) * nt], rate) for i in range(k)]
    threads = {}
    print(f"threads: coahrs.estimate_many on {k} recordings of {nt} samples")
    for variant in ("paper", "extended"):
        warm = [(x[0][:5000], x[1][:5000], x[2][:5000], rate) for x in recs]
        t = time_interleaved({
            1: (lambda v=variant: coahrs.estimate_many(recs, threads=1, frame=FRAME, variant=v),
                lambda v=variant: coahrs.estimate_many(warm, threads=2, frame=FRAME, variant=v)),
            2: (lambda v=variant: coahrs.estimate_many(recs, threads=2, frame=FRAME, variant=v), None)}, R)
        one, two = summary(t[1], k * nt), summary(t[2], k * nt)
        sp = one["median_s"] / two["median_s"]
        threads[variant] = {"threads_1": one, "threads_2": two, "speedup": sp}
        par = two["cpu_median_s"] / two["median_s"]
        threads[variant]["parallelism_2"] = par
        t_proc = process_ceiling(recs, variant, R)
        ceiling = one["median_s"] / t_proc if t_proc else None
        threads[variant]["processes_2_speedup"] = ceiling
        print(f"  {variant:9s} 1 thread {one['median_s']:7.3f} s ({one['ns_per_sample']:6.1f} ns/sample), "
              f"2 threads {two['median_s']:7.3f} s ({two['ns_per_sample']:6.1f} ns/sample): {sp:.2f}x "
              f"(2 threads: CPU/wall = {par:.2f}"
              + (f"; 2 separate processes: {ceiling:.2f}x, what the machine gave two workers)" if ceiling else ")"))
    res["threads"] = threads
    print()
    del recs

    # -- operation counts and floor ------------------------------------------------------------
    if not args.no_flops:
        with tempfile.TemporaryDirectory(prefix="coahrs_speed_") as tmp:
            tmp = Path(tmp)
            count_exe, peak_exe, msg = build_tools(tmp)
            if count_exe is None:
                print(f"operation counts skipped: {msg}\n")
            else:
                data_file = tmp / "trial.bin"
                np.ascontiguousarray(np.hstack([rec.gyr, rec.acc, rec.mag]), dtype=np.float64).tofile(data_file)
                peak = peak_costs(peak_exe)
                flops = {"peak": peak}
                print(f"operation counts per update (counting build, bench/flop_count.cpp, over the "
                      f"{len(rec)} samples of the trial)")
                for variant in ("paper", "extended"):
                    c = count_ops(count_exe, data_file, len(rec), rate, variant)
                    # The counting build must run the very code path of the module: same result.
                    q_mod = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rate, frame=FRAME, variant=variant)[-1]
                    c["same_result_as_module"] = bool(np.allclose(c["quat_last"], q_mod, rtol=0, atol=1e-12))
                    ps = c["per_sample"]
                    fl = floor_ns(ps, peak)
                    meas = batch[f"coahrs {variant}"]["ns_per_sample"]
                    c.update(fl)
                    c["measured_ns"] = meas
                    c["flops_per_ns"] = ps["flops"] / meas
                    flops[variant] = c
                    same = "" if c["same_result_as_module"] else " (WARNING: its result differs from the module's)"
                    print(f"  {variant}{same}: {ps['flops']:.0f} flops (add/sub {ps['add']:.0f}, mul {ps['mul']:.0f}, "
                          f"div {ps['div']:.1f}, sqrt {ps['sqrt']:.1f}); calls: "
                          + ", ".join(f"{op} {ps[op]:.2f}" for op in CALLS if ps[op]) + "; not flops: "
                          f"neg {ps['neg']:.0f}, cmp {ps['cmp']:.0f}, fabs {ps['abs']:.0f}")
                    print(f"    {'step':44s} {'calls':>6s} {'add':>6s} {'mul':>6s} {'div':>5s} {'sqrt':>5s} "
                          f"{'libm calls':>22s}")
                    for s in sorted(c["steps"], key=lambda s: -(sum(s[op] for op in FLOPS))):
                        lib = ", ".join(f"{op} {s[op]:.2f}" for op in CALLS if s[op])
                        print(f"    {s['step'][:44]:44s} {s['calls_per_sample']:6.2f} {s['add']:6.1f} {s['mul']:6.1f} "
                              f"{s['div']:5.1f} {s['sqrt']:5.1f} {lib:>22s}")
                    print(f"    measured {meas:.1f} ns/sample = {c['flops_per_ns']:.2f} flops/ns; throughput floor "
                          f"{fl['throughput_floor_ns']:.1f} ns (arith {fl['arith_ns']:.1f}, divider "
                          f"{fl['divider_ns']:.1f}, libm {fl['calls_ns']:.1f}): measured / floor = "
                          f"{meas / fl['throughput_floor_ns']:.1f}; all ops in one serial chain: "
                          f"{fl['serial_chain_ns']:.0f} ns")
                print("  machine (bench/flop_peak.c, ns per op; throughput / latency): "
                      + ", ".join(f"{k_} {v['throughput_ns']:.2f}/{v['latency_ns']:.2f}" for k_, v in peak.items()))
                print()
                res["flops"] = flops

    # -- float32 accuracy ----------------------------------------------------------------------
    if not args.no_accuracy:
        acc = {}
        files = trial_files(args.data)
        print(f"float32 against float64: total RMSE (deg) on the {len(files)} trials of {args.data}")
        print(f"  {'trial':44s} " + "".join(f"{v + ' f64':>13s} {v + ' f32':>13s} {'diff':>9s}" for v in
                                              ("paper", "extended")))
        per = {v: [] for v in ("paper", "extended")}
        for f in files:
            r = read_broad(f)
            line = f"  {r.name[:44]:44s} "
            for v in ("paper", "extended"):
                e = {}
                for dt_ in ("float64", "float32"):
                    q = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=r.rate_hz, frame=FRAME, variant=v, dtype=dt_)
                    e[dt_] = error_summary(np.asarray(q, dtype=np.float64), r.reference, r.mask).as_dict()["total"]
                per[v].append({"trial": r.name, "float64": e["float64"], "float32": e["float32"],
                               "diff": e["float32"] - e["float64"]})
                line += f"{e['float64']:13.4f} {e['float32']:13.4f} {e['float32'] - e['float64']:+9.4f}"
            print(line)
        for v in ("paper", "extended"):
            d = [x["diff"] for x in per[v]]
            mean_diff = float(np.mean(d))
            acc[v] = {"trials": per[v], "mean_diff_deg": mean_diff, "mean_abs_diff_deg": float(np.mean(np.abs(d))),
                      "max_abs_diff_deg": float(np.max(np.abs(d))),
                      "mean_float64_deg": float(np.mean([x["float64"] for x in per[v]])),
                      "mean_float32_deg": float(np.mean([x["float32"] for x in per[v]]))}
            print(f"  {v}: mean total RMSE {acc[v]['mean_float64_deg']:.4f} (float64) vs "
                  f"{acc[v]['mean_float32_deg']:.4f} (float32): mean difference {mean_diff:+.4f} deg "
                  f"(mean |diff| {acc[v]['mean_abs_diff_deg']:.4f}, max |diff| {acc[v]['max_abs_diff_deg']:.4f})")
        print()
        res["float32_accuracy"] = acc

    # -- targets -------------------------------------------------------------------------------
    targets = []

    def target(ok, text):
        targets.append({"pass": bool(ok), "target": text})

    for name, peer, need in BATCH_TARGETS:
        if peer in batch:
            sp = batch[peer]["ns_per_sample"] / batch[name]["ns_per_sample"]
            sp_cpu = batch[peer]["cpu_ns_per_sample"] / batch[name]["cpu_ns_per_sample"]
            target(sp >= need, f"{name} >= {need:g}x faster than {peer}: {batch[name]['ns_per_sample']:.1f} vs "
                               f"{batch[peer]['ns_per_sample']:.1f} ns/sample = {sp:.2f}x (CPU time: {sp_cpu:.2f}x)")
    if "imufusion Ahrs.update" in stream:
        peer = stream["imufusion Ahrs.update"]["ns_per_sample"]
        for variant in ("paper", "extended"):
            own = stream[f"coahrs Observer.update {variant}"]["ns_per_sample"]
            target(own < peer, f"Observer.update ({variant}) faster than imufusion Ahrs.update: {own:.0f} vs "
                               f"{peer:.0f} ns/call = {peer / own:.2f}x")
    for variant, t in threads.items():
        ceiling = f" (2 processes: {t['processes_2_speedup']:.2f}x)" if t.get("processes_2_speedup") else ""
        target(t["speedup"] >= THREADS_TARGET, f"estimate_many ({variant}) 2 threads >= {THREADS_TARGET}x 1 thread: "
                                              f"{t['speedup']:.2f}x{ceiling}")
    if "float32_accuracy" in res:
        for v, r in res["float32_accuracy"].items():
            target(abs(r["mean_diff_deg"]) <= FLOAT32_RMSE_TOL_DEG,
                   f"float32 {v}: |mean total RMSE difference| <= {FLOAT32_RMSE_TOL_DEG} deg: "
                   f"{r['mean_diff_deg']:+.4f} deg")
    res["targets"] = targets
    res["machine"]["load_average_after"] = load_average()
    res["run_time_s"] = time.perf_counter() - t_start
    print("targets:")
    for t in targets:
        print(f"  {'PASS' if t['pass'] else 'FAIL'}  {t['target']}")
    print(f"\nrun time {res['run_time_s']:.0f} s; load average before {mc['load_average_before']}, "
          f"after {res['machine']['load_average_after']}")
    try:
        busy = float(mc["load_average_before"].split()[0]) > 0.5 * (os.cpu_count() or 1)
    except (ValueError, IndexError):
        busy = False
    if busy:
        print("note: other processes were running (load average above half the cores): wall-clock times, and the "
              "threads speed-up most of all, suffer; compare the CPU-time column, or rerun on an idle machine")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
