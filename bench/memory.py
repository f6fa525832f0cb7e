"""Peak memory and cost per sample of ``coahrs run`` on files of 10^4 .. 10^8 samples.

For each size N this writes a Parquet recording of N samples (gyr, acc, mag as float32 columns,
36 bytes a sample, in row groups of 10^6 rows; a 1000-s simulated random rotation at 100 Hz,
repeated), runs ``coahrs run FILE --rate 100 -o OUT.parquet`` on it in a fresh Python process
under ``/usr/bin/time -v``, checks that the output has N rows, deletes both files and prints:

    samples   run s   ns/sample   cpu ns/sample   process s   peak RSS MB   input MB   output MB

``run s`` is the time of ``coahrs.cli.main(["run", ...])`` inside the process (imports excluded),
``ns/sample`` that over N, ``cpu ns/sample`` the CPU time (user + system) of the same call over N
(less sensitive to other load on the machine),
``process s`` the wall-clock time of the whole process, ``peak RSS MB`` the maximum resident set
size of the process (``/usr/bin/time -v``; the process's own ``getrusage`` where ``time`` is
missing). ``coahrs run`` reads the file in chunks (``--chunk-samples``, default 10^6), carries the
observer state across them and writes each chunk's orientation before reading the next, so the
peak memory depends on the chunk size, not on N.

The largest case needs about 100 bytes a sample on disk (3.6 GB in, 6.4 GB out for 10^8
samples); sizes that do not fit in the free space of --dir (less a 2 GB margin) are skipped, said
so. Usage::

    python3 bench/memory.py                       # 1e4 1e5 1e6 1e7 1e8 (minutes for 1e8)
    python3 bench/memory.py --sizes 1e4,1e6 --chunk-samples 250000 --dir /tmp

Then it fits ``run s = a + b·N`` (the fixed cost of a file, a, and the cost per sample, b) and
prints ``(run s − a)/N``, the cost per sample once the fixed cost is set aside.

Measured 2026-12-12 18:02 (2 CPU cores, idle, Python 3.11, pyarrow 26, default chunk of 10^6):

    samples     run s  ns/sample  cpu ns/sample  process s  peak RSS MB   input MB  output MB
      10000      0.06       6411           6227       0.78          133        0.5        0.6
     100000      0.16       1568           1562       0.84          184        5.4        6.0
    1000000      0.97        971            948       1.65          547       22.7       60.1
   10000000      7.59        759            735       8.30          732      226.7      600.8
  100000000     70.36        704            696      71.21          728     2266.5     6006.1

    fit run s = a + b·N (relative least squares): a = 0.060 s per file, b = 781 ns per sample;
    cost per sample without the fixed cost, (run s − a)/N:
          10000        413 ns/sample
         100000        968 ns/sample
        1000000        911 ns/sample
       10000000        753 ns/sample
      100000000        703 ns/sample

The peak memory is the plateau of the 10^6-sample chunks (about 700 bytes a sample of chunk;
``--chunk-samples 250000`` peaks near 360 MB), whatever N. The cost per sample does not grow
with N: it falls from about 0.95 µs (10^5-10^6 samples: one chunk, whose first-use costs of fresh
arrays count in full) to 0.70 µs at 10^8, and below 10^5 samples the fixed cost of a file (60 ms:
argument parsing, opening and checking it, the writer) dominates the total (6.4 µs a sample at
10^4; the 10^4 row of the split is within the fit's error). Of the 0.7 µs, the filter takes 0.15
(paper mode); the rest is reading, the unit checks, the Euler angles and writing eight float64
columns (the tiled input makes the output no smaller than 60 bytes a sample).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROW_GROUP = 1_000_000
RATE_HZ = 100.0
BYTES_PER_SAMPLE = 9 * 4 + 8 * 8 + 4       # input float32 x 9, output float64 x 8, slack
MARGIN = 2 << 30

CHILD = r"""
import json, resource, sys, time
import pandas, pyarrow.parquet                   # the imports, outside the timed part
from coahrs import cli
inp, out, chunk = sys.argv[1], sys.argv[2], sys.argv[3]
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
t0, c0 = time.perf_counter(), cpu()
status = cli.main(["run", inp, "--rate", "100", "-o", out, "--chunk-samples", chunk])
seconds, cpu_s = time.perf_counter() - t0, cpu() - c0
print(json.dumps({"status": status, "seconds": seconds, "cpu_s": cpu_s,
                  "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def segment(n=100_000):
    """``n`` samples of a simulated random rotation (float32 columns gyr_x .. mag_z)."""
    from coahrs import sim

    m = sim.make_recording("random", duration_s=(n - 1) / RATE_HZ, rate_hz=RATE_HZ, frame="NED", seed=0)
    data = np.hstack([m.gyr, m.acc, m.mag]).astype(np.float32)
    assert data.shape[0] == n, data.shape
    return data


def write_input(path, n, seg):
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = [f"{g}_{a}" for g in ("gyr", "acc", "mag") for a in "xyz"]
    schema = pa.schema([(c, pa.float32()) for c in names])
    reps = -(-ROW_GROUP // len(seg))
    block = np.tile(seg, (reps, 1))[:ROW_GROUP]
    with pq.ParquetWriter(str(path), schema) as w:
        for start in range(0, n, ROW_GROUP):
            rows = block[: min(ROW_GROUP, n - start)]
            w.write_table(pa.table({c: rows[:, j] for j, c in enumerate(names)}, schema=schema),
                          row_group_size=ROW_GROUP)


def measure(inp, out, chunk):
    cmd = [sys.executable, "-c", CHILD, str(inp), str(out), str(chunk)]
    timed = os.access("/usr/bin/time", os.X_OK)
    if timed:
        cmd = ["/usr/bin/time", "-v"] + cmd
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        raise SystemExit(f"coahrs run failed (exit {r.returncode}):\n{r.stdout}\n{r.stderr}")
    res = json.loads(lines[-1])
    rss_kb = res["maxrss_kb"]
    if timed:
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr)
        if m:
            rss_kb = int(m.group(1))
        m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", r.stderr)
        if m:
            wall = sum(float(x) * 60 ** i for i, x in enumerate(reversed(m.group(1).split(":"))))
    return res["seconds"], res["cpu_s"], wall, rss_kb / 1024.0, "/usr/bin/time -v" if timed else "getrusage"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6,1e7,1e8", help="samples, comma-separated")
    ap.add_argument("--chunk-samples", type=int, default=1_000_000, help="coahrs run --chunk-samples")
    ap.add_argument("--dir", default=None, help="folder for the files (default: a temporary folder)")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args(argv)
    sizes = [int(float(s)) for s in args.sizes.split(",") if s.strip()]
    folder = Path(tempfile.mkdtemp(prefix="coahrs-memory-", dir=args.dir))
    import pyarrow.parquet as pq

    seg = segment()
    rows = []
    head = (f"{'samples':>11}  {'run s':>8}  {'ns/sample':>9}  {'cpu ns/sample':>13}  {'process s':>9}  "
            f"{'peak RSS MB':>11}  {'input MB':>9}  {'output MB':>9}")
    print(f"coahrs run FILE.parquet --rate 100 -o OUT.parquet --chunk-samples {args.chunk_samples} "
          f"(paper variant; files in {folder})")
    print(head, flush=True)
    try:
        for n in sizes:
            free = shutil.disk_usage(folder).free
            need = n * BYTES_PER_SAMPLE
            if need > free - MARGIN:
                print(f"{n:>11}  skipped: needs about {need / 1e9:.1f} GB on disk, {free / 1e9:.1f} GB free",
                      flush=True)
                continue
            inp, out = folder / f"in_{n}.parquet", folder / f"out_{n}.parquet"
            t0 = time.perf_counter()
            write_input(inp, n, seg)
            gen = time.perf_counter() - t0
            try:
                seconds, cpu_s, wall, rss_mb, how = measure(inp, out, args.chunk_samples)
                got = pq.ParquetFile(str(out)).metadata.num_rows
                if got != n:
                    raise SystemExit(f"{out}: {got} rows, expected {n}")
                row = {"samples": n, "run_s": seconds, "ns_per_sample": 1e9 * seconds / n,
                       "cpu_ns_per_sample": 1e9 * cpu_s / n, "process_s": wall,
                       "peak_rss_mb": rss_mb, "input_mb": inp.stat().st_size / 1e6,
                       "output_mb": out.stat().st_size / 1e6, "generate_s": gen, "rss_from": how,
                       "chunk_samples": args.chunk_samples}
            finally:
                for p in (inp, out):
                    p.unlink(missing_ok=True)
            rows.append(row)
            print(f"{n:>11}  {row['run_s']:>8.2f}  {row['ns_per_sample']:>9.0f}  {row['cpu_ns_per_sample']:>13.0f}  "
                  f"{row['process_s']:>9.2f}  "
                  f"{row['peak_rss_mb']:>11.0f}  {row['input_mb']:>9.1f}  {row['output_mb']:>9.1f}", flush=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    report_fixed_cost(rows)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return rows


def report_fixed_cost(rows):
    """Split each run into a fixed cost per file and a cost per sample, and print both.

    ``run s = a + b·N`` fitted by least squares on the relative error (each size counts alike);
    ``a`` is what a file costs whatever its length (argument parsing, opening and checking it, the
    writer), ``(run s − a)/N`` the cost per sample once that is set aside, which is what must not
    grow with N. Adds ``marginal_ns_per_sample`` to each row.
    """
    if len(rows) < 2:
        return
    n = np.array([r["samples"] for r in rows], dtype=float)
    t = np.array([r["run_s"] for r in rows])
    w = 1.0 / t
    a, b = np.linalg.lstsq(np.column_stack([w, w * n]), np.ones_like(t), rcond=None)[0]
    print(f"\nfit run s = a + b·N (relative least squares): a = {a:.3f} s per file, b = {b * 1e9:.0f} ns per "
          f"sample;\ncost per sample without the fixed cost, (run s − a)/N:")
    for r in rows:
        r["fixed_s"] = float(a)
        r["marginal_ns_per_sample"] = 1e9 * (r["run_s"] - a) / r["samples"]
        print(f"{r['samples']:>11}  {r['marginal_ns_per_sample']:>9.0f} ns/sample", flush=True)


if __name__ == "__main__":
    main()
