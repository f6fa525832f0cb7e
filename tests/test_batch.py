"""``coahrs batch`` and ``coahrs tune --scheduler`` on a real Dask cluster.

A scheduler and two single-threaded workers run as subprocesses on 127.0.0.1 (connection through
a scheduler file in a temporary folder); ``coahrs batch`` runs as a subprocess against them on
small simulated recordings in three formats and a corrupt CSV: every output equals what
``coahrs run`` writes for the same file, the corrupt file is reported with ``coahrs run``'s
message, the exit status is 1, a rerun skips everything complete and redoes what changed. A
second cluster loses one worker (SIGKILL) mid-batch, and the batch still completes with every
output correct and no temporary file left. The default local cluster (``--workers``) and the
tuning on a cluster are checked too. Skipped without dask.distributed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip(
    "distributed", reason="dask.distributed is not installed (pip install 'dask[distributed]', or coahrs[test])")

from coahrs import cli as coahrs_cli  # noqa: E402
from coahrs import sim, tuning  # noqa: E402
from coahrs.io import Recording, read_orientation, write_recording  # noqa: E402

TIMEOUT = 180


def _env():
    return dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")


def coahrs(*args, cwd=None, expect=0):
    r = subprocess.run([sys.executable, "-m", "coahrs", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, env=_env(), timeout=TIMEOUT)
    assert r.returncode == expect, f"exit {r.returncode} (expected {expect})\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    return r


# ------------------------------------------------------------------------------------------------
# A cluster of subprocesses
# ------------------------------------------------------------------------------------------------


class Cluster:
    """``dask scheduler`` and ``n`` ``dask worker --no-nanny`` processes; :meth:`stop` ends them."""

    def __init__(self, folder: Path, n_workers: int = 2):
        self.folder = folder
        self.procs = []
        self.workers = []
        file = folder / "scheduler.json"
        log = open(folder / "scheduler.log", "w")
        self.procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(file)],
            stdout=log, stderr=subprocess.STDOUT, env=_env(), cwd=folder))
        deadline = time.monotonic() + 60
        while not file.is_file() or not file.read_text().strip():
            if self.procs[0].poll() is not None or time.monotonic() > deadline:
                self.stop()
                pytest.fail(f"the Dask scheduler did not start:\n{(folder / 'scheduler.log').read_text()}")
            time.sleep(0.1)
        self.address = json.loads(file.read_text())["address"]
        for i in range(n_workers):
            wdir = folder / f"worker{i}"          # the workers run elsewhere: the batch sends absolute paths
            wdir.mkdir()
            wlog = open(folder / f"worker{i}.log", "w")
            p = subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--no-nanny", "--nthreads", "1",
                 "--no-dashboard", "--name", f"w{i}", "--local-directory", str(wdir), "--death-timeout", "60"],
                stdout=wlog, stderr=subprocess.STDOUT, env=_env(), cwd=wdir)
            self.procs.append(p)
            self.workers.append(p)
        with distributed.Client(self.address, timeout=60) as client:
            client.wait_for_workers(n_workers, timeout=90)

    def logs(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()}" for p in sorted(self.folder.glob("*.log")))

    def stop(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=15)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    yield c
    c.stop()


@pytest.fixture
def fresh_cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster-kill"))
    yield c
    c.stop()


# ------------------------------------------------------------------------------------------------
# Recordings
# ------------------------------------------------------------------------------------------------


def _sim(kind, seed, frame="NED", duration_s=20.0):
    m = sim.make_recording(kind, duration_s=duration_s, rate_hz=100.0, frame=frame, seed=seed)
    return Recording(gyr=m.gyr, acc=m.acc, mag=m.mag, rate_hz=m.rate_hz, reference=m.quat, reference_frame=frame,
                     t_s=m.t_s, name=f"sim-{kind}")


def _csv(path, rec, bad_line=None):
    """A plain CSV (time, gyr, acc, mag; no reference); ``bad_line``: that line's gyr_y is 'abc'."""
    cols = [rec.t_s, *rec.gyr.T, *rec.acc.T, *rec.mag.T]
    lines = ["time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z"]
    lines += [",".join(repr(float(v)) for v in row) for row in zip(*cols)]
    if bad_line is not None:
        parts = lines[bad_line - 1].split(",")
        parts[2] = "abc"
        lines[bad_line - 1] = ",".join(parts)
    Path(path).write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recordings")
    files = {"robot": folder / "robot.npz", "human": folder / "human.parquet", "plain": folder / "plain.csv",
             "bad": folder / "bad.csv"}
    write_recording(files["robot"], _sim("robot", 0))
    write_recording(files["human"], _sim("human", 1, "ENU"))
    _csv(files["plain"], _sim("random", 2, duration_s=10.0))
    _csv(files["bad"], _sim("random", 3, duration_s=5.0), bad_line=40)
    return files


def assert_same_orientation(a, b):
    x, y = read_orientation(a), read_orientation(b)
    assert sorted(x) == sorted(y), (sorted(x), sorted(y))
    for k in x:
        if isinstance(x[k], np.ndarray):
            assert np.array_equal(x[k], y[k], equal_nan=True), f"{a} and {b} differ in {k}"
        else:
            assert x[k] == y[k], k


def no_temporaries(folder):
    left = [p.name for p in Path(folder).iterdir() if p.name.endswith(".tmp")]
    assert not left, f"temporary files left in {folder}: {left}"


def summary(folder):
    doc = json.loads((Path(folder) / "summary.json").read_text())
    return doc, {Path(f["input"]).name: f for f in doc["files"]}


# ------------------------------------------------------------------------------------------------
# The batch on a cluster
# ------------------------------------------------------------------------------------------------

OPTIONS = ("--variant", "extended", "--outputs", "bias,flags")


def run_here(*args, expect=0):
    """``coahrs run ARGS`` in this process (the code the command runs)."""
    assert coahrs_cli.main([str(a) for a in ("run", *args)]) == expect


def test_batch_on_a_cluster(cluster, data, tmp_path, capsys):
    out = tmp_path / "out"
    inputs = [data["robot"], data["human"], data["plain"], data["bad"]]
    r = coahrs("batch", *inputs, "-o", out, "--scheduler", cluster.address, *OPTIONS, expect=1)

    # every output is exactly what `coahrs run` writes for the same file and options
    ref = tmp_path / "ref"
    ref.mkdir()
    coahrs("run", data["robot"], "-o", ref / "robot.parquet", *OPTIONS)     # the command, once
    for name in ("human", "plain"):
        run_here(data[name], "-o", ref / f"{data[name].stem}.parquet", *OPTIONS)
    for name in ("robot", "human", "plain"):
        assert_same_orientation(out / f"{data[name].stem}.parquet", ref / f"{data[name].stem}.parquet")
    assert not (out / "bad.parquet").exists()
    no_temporaries(out)

    # the corrupt file: the message of `coahrs run`, the others done
    capsys.readouterr()
    run_here(data["bad"], "-o", ref / "bad.parquet", *OPTIONS, expect=1)
    message = capsys.readouterr().err.strip().splitlines()[-1]
    assert message.startswith("coahrs: error: ") and ":40:gyr_y: not a number: 'abc'" in message
    reason = message[len("coahrs: error: "):]
    doc, files = summary(out)
    assert doc["counts"] == {"done": 3, "skipped": 0, "failed": 1}
    assert files["bad.csv"]["status"] == "failed" and files["bad.csv"]["reason"] == reason
    for name, n in (("robot.npz", 2001), ("human.parquet", 2001), ("plain.csv", 1001)):
        assert files[name]["status"] == "done" and files[name]["samples"] == n and files[name]["seconds"] > 0
    assert reason in r.stdout and "3 done, 0 skipped, 1 failed" in r.stdout
    progress = [line for line in r.stderr.splitlines() if line.startswith("coahrs batch: [")]
    assert len(progress) == 4 and progress[-1].startswith("coahrs batch: [4/4]")
    assert any(f"failed {data['bad']}: {reason}" in line for line in progress)
    sidecar = json.loads((out / "robot.parquet.coahrs.json").read_text())
    assert sidecar["samples"] == 2001 and sidecar["input"] == str(data["robot"])
    assert sidecar["options"]["variant"] == "extended" and sidecar["options"]["outputs"] == ["bias", "flags"]

    # a rerun skips everything complete (the corrupt file fails again)
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.parquet")}
    r = coahrs("batch", *inputs, "-o", out, "--scheduler", cluster.address, *OPTIONS, expect=1)
    doc, files = summary(out)
    assert doc["counts"] == {"done": 0, "skipped": 3, "failed": 1}
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.parquet")} == stamps
    assert "0 done, 3 skipped, 1 failed" in r.stdout
    # ... and without the corrupt file there is nothing to do: exit 0, no cluster needed
    r = coahrs("batch", *inputs[:3], "-o", out, "--scheduler", "tcp://127.0.0.1:9", *OPTIONS)
    assert "0 done, 3 skipped, 0 failed" in r.stdout and "nothing to compute" in r.stdout

    # a changed input, a changed option, a damaged output: done again
    os.utime(data["plain"], ns=(time.time_ns(), time.time_ns()))
    (out / "human.parquet").write_bytes(b"damaged")
    coahrs("batch", *inputs[:3], "-o", out, "--scheduler", cluster.address, *OPTIONS)
    _, files = summary(out)
    assert {k: f["status"] for k, f in files.items()} == {"robot.npz": "skipped", "human.parquet": "done",
                                                          "plain.csv": "done"}
    assert_same_orientation(out / "human.parquet", ref / "human.parquet")
    coahrs("batch", data["robot"], "-o", out, "--scheduler", cluster.address, "--variant", "extended",
           "--outputs", "bias")
    _, files = summary(out)
    assert files["robot.npz"]["status"] == "done"
    assert "flags" not in read_orientation(out / "robot.parquet")


def test_batch_survives_a_killed_worker(fresh_cluster, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    base = _sim("random", 7, duration_s=600.0)           # 60 001 samples
    reps = 4
    inputs = []
    for i in range(6):                                    # 240 004 samples each: about a second of work
        rec = Recording(gyr=np.tile(base.gyr, (reps, 1)) + 1e-3 * i, acc=np.tile(base.acc, (reps, 1)),
                        mag=np.tile(base.mag, (reps, 1)), rate_hz=100.0, name=f"f{i}")
        inputs.append(folder / f"f{i}.parquet")
        write_recording(inputs[-1], rec)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "coahrs", "batch", *map(str, inputs), "-o", str(out),
                             "--scheduler", fresh_cluster.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env())
    try:
        lines = []
        for line in proc.stderr:                          # the first file done: kill the worker that did
            lines.append(line)                            # it, now in the middle of its next file
            if "] done " in line:
                break
        else:
            pytest.fail(f"no file done:\n{''.join(lines)}{proc.stdout.read()}")
        first = line.split("] done ", 1)[1].split(":", 1)[0]
        pid = int(json.loads((out / (Path(first).name + ".coahrs.json")).read_text())["worker"].rsplit(":", 1)[1])
        victim = next(w for w in fresh_cluster.workers if w.pid == pid)
        assert victim.poll() is None, "".join(lines)
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
        rest, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    stderr = "".join(lines) + err
    assert proc.returncode == 0, f"exit {proc.returncode}\n{rest}\n{stderr}\n{fresh_cluster.logs()}"
    doc, files = summary(out)
    assert doc["counts"] == {"done": 6, "skipped": 0, "failed": 0}, rest
    done_by = [json.loads(Path(f["sidecar"]).read_text())["worker"] for f in doc["files"]]
    assert sum(w.endswith(f":{victim.pid}") for w in done_by) == 1, done_by     # nothing after the kill
    no_temporaries(out)
    ref = tmp_path / "ref"
    ref.mkdir()
    for p in inputs:
        run_here(p, "-o", ref / p.name)
        assert_same_orientation(out / p.name, ref / p.name)
        assert files[p.name]["samples"] == reps * 60001


# ------------------------------------------------------------------------------------------------
# The local cluster, usage errors
# ------------------------------------------------------------------------------------------------


def test_batch_on_the_default_local_cluster(data, tmp_path):
    out = tmp_path / "out"
    report = tmp_path / "report.json"
    r = coahrs("batch", data["robot"], data["plain"], "-o", out, "--workers", "2", "--output-format", "csv",
               "--summary-json", report)
    assert "local cluster of 2 worker processes" in r.stdout and "2 done, 0 skipped, 0 failed" in r.stdout
    assert not (out / "summary.json").exists()
    doc = json.loads(report.read_text())
    assert [f["status"] for f in doc["files"]] == ["done", "done"]
    for name in ("robot", "plain"):
        run_here(data[name], "-o", tmp_path / f"{name}.csv")
        assert (out / f"{name}.csv").read_bytes() == (tmp_path / f"{name}.csv").read_bytes()


def test_batch_usage_errors(data, tmp_path):
    twin = tmp_path / "other"
    twin.mkdir()
    (twin / "robot.npz").write_bytes(data["robot"].read_bytes())
    r = coahrs("batch", data["robot"], twin / "robot.npz", "-o", tmp_path / "out", expect=2)
    assert "would both write" in r.stderr and "--keep-tree" in r.stderr
    r = coahrs("batch", data["robot"], "-o", tmp_path / "out", "--variant", "paper", "--set", "k_lin=-1",
               expect=2)
    assert "k_lin" in r.stderr
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------
# Tuning on the cluster
# ------------------------------------------------------------------------------------------------


def test_tune_on_a_cluster(cluster, data, tmp_path):
    paths = [str(data["robot"]), str(data["human"])]
    kw = dict(max_evals=8, folds=None, start={"k_lin": 2.0}, variant="paper")
    here = tuning.tune(paths, **kw)
    there = tuning.tune(paths, scheduler=cluster.address, **kw)
    assert there.params == here.params and there.per_recording == here.per_recording
    recs = [_sim("robot", 0), _sim("human", 1, "ENU")]       # Recordings, sent to the workers once
    assert tuning.tune(recs, scheduler=cluster.address, **kw).params == here.params
    coahrs("tune", *paths, "--scheduler", cluster.address, "--max-evals", "8", "--folds", "none",
           "--variant", "paper", "--set", "k_lin=2.0", "-o", tmp_path / "tuned.json")
    doc = json.loads((tmp_path / "tuned.json").read_text())
    assert doc["params"] == json.loads(json.dumps(here.params))
