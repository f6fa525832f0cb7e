"""``coahrs batch``: many recordings through ``coahrs run``, in parallel on Dask.

Each INPUT goes through exactly the code of ``coahrs run`` (:func:`coahrs.pipeline.run_file`:
the same readers, options, chunked estimation and writers) in a Dask worker process, and is
written to ``OUTDIR/STEM.FORMAT``:

- locally by default, on a :class:`distributed.LocalCluster` of ``--workers N`` worker processes
  (one thread each), or on an existing cluster with ``--scheduler tcp://HOST:PORT`` (its workers
  must have coahrs installed and see the inputs and OUTDIR at the same paths, e.g. on a shared
  file system);
- a file that fails is reported with the message ``coahrs run`` gives for it and the others go
  on; a worker that dies is replaced by the cluster and its file recomputed elsewhere (a file
  whose worker dies ``distributed.scheduler.allowed-failures`` + 1 times, 4 by default, is
  reported failed);
- every output is written atomically (a temporary file in OUTDIR renamed into place: never a
  half-written file, even when the worker is killed) and then gets a sidecar
  ``STEM.FORMAT.coahrs.json``, also written atomically, recording the input's absolute path,
  size and modification time, a key of the options (variant, parameters as resolved, reading
  options, extra outputs, format, coahrs version), the output's size and modification time, the
  samples and the time taken. A rerun skips every file whose sidecar matches (resumable); a
  changed input, option or output is processed again; ``--force`` processes everything;
- one line per finished file on stderr, a table on stdout and ``OUTDIR/summary.json`` (or
  ``--summary-json FILE``) with each file's status (done / skipped / failed and why), samples
  and seconds.

**Sessions.** With a body model (``coahrs batch --model MODEL FOLDER... -o OUTDIR``,
``run_batch(..., model=...)``) each INPUT is a session folder (one subject or trial: a file per
sensor, named by it) and goes through exactly the code of ``coahrs joints``
(:func:`coahrs.joints_pipeline.run_joints`) to ``OUTDIR/FOLDER.csv``, with the same sidecars, table and
summary; a folder's fingerprint is its files' total size and latest modification time, and the
model file's content is part of the options' key.

Exit status: 0 when every file is done or skipped, 1 when any file failed, 2 for a usage error
(bad options; nothing is processed). :func:`run_batch` is the whole command, for Python too: it
takes the option dataclasses of :mod:`coahrs.pipeline`.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import logging
import os
import re
import socket
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

from .errors import EXIT_INPUT, EXIT_OK, InputError, UsageError, classify, one_line
from .files import AtomicPath, json_safe
from .pipeline import EstimationOptions, OutputOptions, ReadOptions, run_file

__all__ = ["OUTPUT_FORMATS", "SIDECAR_SUFFIX", "process_file", "dask_client", "run_batch"]

#: ``--output-format`` -> suffix of the orientation files.
OUTPUT_FORMATS = {"parquet": ".parquet", "csv": ".csv", "h5": ".h5"}
#: The sidecar of ``OUTDIR/NAME`` is ``OUTDIR/NAME`` + this.
SIDECAR_SUFFIX = ".coahrs.json"
SIDECAR_FORMAT = "coahrs-batch-output"
SUMMARY_FORMAT = "coahrs-batch-summary"
FORMAT_VERSION = 1

_INSTALL_HINT = "pip install 'dask[distributed]' (or: pip install 'coahrs[batch]')"


# ------------------------------------------------------------------------------------------------
# On the worker: one file
# ------------------------------------------------------------------------------------------------


def _stat(path) -> dict:
    """Size and modification time of a file; of a folder (a session), its files' total size and
    latest modification time, so that a file changed, added or removed in it counts."""
    if os.path.isdir(path):
        files = [e.stat() for e in os.scandir(path) if e.is_file() and not e.name.startswith(".")]
        return {"size": sum(int(st.st_size) for st in files),
                "mtime_ns": max([int(st.st_mtime_ns) for st in files] + [int(os.stat(path).st_mtime_ns)])}
    st = os.stat(path)
    return {"size": int(st.st_size), "mtime_ns": int(st.st_mtime_ns)}


def _run(spec, src, out):
    """``(samples, summary text)`` of ``coahrs run`` on the file ``src`` or, with a model in
    ``spec["joints"]``, of ``coahrs joints`` on the session folder ``src``."""
    joints = spec.get("joints")
    if joints is None:
        # A worker never draws progress bars, even where its stderr is the terminal of `coahrs batch`.
        run = run_file(src, out, reading=spec["reading"], estimation=spec["estimation"], outputs=spec["outputs"],
                       progress=False)
        return int(run.summary.samples), run.text
    from .body.joints_files import joints_summary
    from .joints_pipeline import run_joints

    result = run_joints(joints["model"], src, out, read_options=joints["read_options"], **joints["options"])
    return len(result), joints_summary(result)


def _write_json(path, doc) -> None:
    """``doc`` as JSON, written atomically (a temporary file in the same folder, renamed)."""
    text = json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n"
    with AtomicPath(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def _unlink(path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def process_file(spec: dict) -> dict:
    """Run :func:`coahrs.pipeline.run_file` on one file (on a worker) and write its sidecar; never raises.

    ``spec``: ``input``, ``output`` (absolute paths), ``reading``, ``estimation``, ``outputs``
    (the option dataclasses of :mod:`coahrs.pipeline`), ``joints`` (None, or for a session folder:
    ``model``, the model file, ``options`` of :func:`coahrs.joints_pipeline.run_joints` and ``read_options``),
    ``key`` and ``options`` (the options' key
    and what went into it, for the sidecar) and ``spell`` (how messages name an option, see
    :func:`coahrs.errors.classify`; None: the Python keyword). Returns a dict with ``status``
    "done" or "failed", ``reason`` (the message ``coahrs run`` gives), ``exit`` (its exit status),
    ``samples``, ``seconds``, ``warnings`` and ``summary`` (the paragraph ``coahrs run`` prints).
    """
    from .errors import message_of

    spell = spec.get("spell")
    src, out = spec["input"], spec["output"]
    sidecar = out + SIDECAR_SUFFIX
    t0 = time.perf_counter()
    result = {"input": src, "output": out, "sidecar": sidecar, "status": "failed", "reason": None, "exit": None,
              "samples": None, "seconds": None, "warnings": [], "summary": None,
              "worker": f"{socket.gethostname()}:{os.getpid()}"}
    caught = []

    def messages():
        return list(dict.fromkeys(one_line(message_of(w.message, spell)) for w in caught))

    try:
        _unlink(sidecar)                       # the output is about to change: no stale "complete"
        before = _stat(src) if os.path.exists(src) else None
        # catch_warnings is process-wide: with several threads per worker a warning may be listed
        # under another file of the same worker (LocalCluster runs one thread per worker).
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            samples, text = _run(spec, src, out)
        seconds = time.perf_counter() - t0
        doc = {"format": SIDECAR_FORMAT, "version": FORMAT_VERSION, "input": src,
               "input_size": before["size"], "input_mtime_ns": before["mtime_ns"], "key": spec["key"],
               "options": spec.get("options"), "output": out, "samples": samples, "seconds": seconds,
               "summary": text, "warnings": messages(), "worker": result["worker"],
               "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        o = _stat(out)
        doc.update(output_size=o["size"], output_mtime_ns=o["mtime_ns"])
        _write_json(sidecar, doc)
        result.update(status="done", exit=EXIT_OK, samples=samples, seconds=seconds, warnings=doc["warnings"],
                      summary=text)
    except Exception as exc:                   # reported, like `coahrs run` does, and the batch goes on
        status, msg = classify(exc, spell)
        if status == EXIT_INPUT and msg.startswith("internal error"):
            result["traceback"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        result.update(reason=msg, exit=status, seconds=time.perf_counter() - t0, warnings=messages())
    return result


# ------------------------------------------------------------------------------------------------
# On the client: the plan, the sidecars, the cluster
# ------------------------------------------------------------------------------------------------


@dataclass
class _Task:
    label: str                    # the input as given
    input: str                    # absolute
    output: str                   # absolute
    shown: str                    # the output below OUTDIR as given
    result: dict = field(default_factory=dict)

    def as_given(self, text):
        """``text`` (a message or summary of the worker) with the input's absolute path as given."""
        return None if text is None else str(text).replace(self.input, self.label)

    @property
    def sidecar(self) -> str:
        return self.output + SIDECAR_SUFFIX


def _options_key(reading: ReadOptions, opts: EstimationOptions, outputs: OutputOptions, output_format: str,
                 joints=None) -> tuple:
    """``(key, options)``: what decides the content of an output, and its SHA-256 (hex)."""
    from . import __version__

    if joints is not None:
        model = Path(joints["model"])
        options = json_safe({"coahrs_version": __version__, "model": str(model.resolve()),
                             "model_sha256": hashlib.sha256(model.read_bytes()).hexdigest(),
                             "joints": joints["options"], "read": joints["read_options"], "output_format": output_format})
        text = json.dumps(options, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest(), options
    cal = opts.mag_calibration
    options = json_safe({
        "coahrs_version": __version__, "variant": opts.variant, "params": opts.params, "frame": opts.frame,
        "initial_quat": None if opts.initial_quat is None else list(opts.initial_quat), "use_mag": opts.use_mag,
        "mag_calibration": None if cal is None else cal.as_dict(),
        "read": reading.reader_kwargs(), "outputs": list(outputs.extra), "output_format": output_format,
    })
    text = json.dumps(options, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest(), options


def _plan(inputs, outdir: Path, suffix: str, keep_tree: bool) -> List[_Task]:
    seen, tasks = set(), []
    absolute = []
    for given in map(str, inputs):             # labels are text (an os.PathLike as given, too)
        a = os.path.abspath(given)
        if a in seen:
            continue                          # the same file twice: once
        seen.add(a)
        absolute.append((given, a))
    base = None
    if keep_tree and absolute:
        base = os.path.commonpath([os.path.dirname(a) for _, a in absolute])
    by_output = {}
    for given, a in absolute:
        rel = Path(os.path.relpath(a, base)).with_suffix(suffix) if keep_tree else Path(Path(a).stem + suffix)
        out = str((outdir / rel).resolve())
        if out in by_output:
            hint = "" if keep_tree else "; give --keep-tree to keep their folders below OUTDIR"
            raise UsageError(f"{by_output[out]} and {given} would both write {out}{hint}")
        by_output[out] = given
        tasks.append(_Task(label=given, input=a, output=out, shown=str(outdir / rel)))
    return tasks


def _complete(task: _Task, key: str) -> Optional[dict]:
    """The sidecar of ``task``'s output where the output is complete and up to date, else None."""
    try:
        doc = json.loads(Path(task.sidecar).read_text(encoding="utf-8"))
        if not (isinstance(doc, dict) and doc.get("format") == SIDECAR_FORMAT and doc.get("key") == key
                and doc.get("input") == task.input and doc.get("output") == task.output):
            return None
        i, o = _stat(task.input), _stat(task.output)
    except (OSError, ValueError):
        return None
    if (doc.get("input_size"), doc.get("input_mtime_ns")) != (i["size"], i["mtime_ns"]):
        return None
    if (doc.get("output_size"), doc.get("output_mtime_ns")) != (o["size"], o["mtime_ns"]):
        return None
    return doc


_TMP = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{8}\.tmp$")


def _remove_stale_temporaries(tasks: List[_Task]) -> None:
    """Temporary files left by a killed worker (``.NAME.XXXXXXXX.tmp``) of this batch's outputs and
    sidecars; called once every task has finished."""
    names = {}
    for t in tasks:
        for p in (t.output, t.sidecar):
            names.setdefault(os.path.dirname(p), set()).add(os.path.basename(p))
    for folder, wanted in names.items():
        try:
            entries = os.listdir(folder)
        except OSError:
            continue
        for entry in entries:
            m = _TMP.match(entry)
            if m and m.group("name") in wanted:
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(folder, entry))


@contextlib.contextmanager
def dask_client(scheduler: Optional[str] = None, workers: int = 1):
    """A ``distributed.Client``: of the cluster at ``scheduler`` (``tcp://HOST:PORT``), or of a
    :class:`distributed.LocalCluster` of ``workers`` processes (one thread each) closed on exit.

    Raises ImportError (with how to install) without dask.distributed, OSError naming the address
    when the scheduler cannot be reached.
    """
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(f"needs dask.distributed: {_INSTALL_HINT}") from exc
    if scheduler:
        try:
            client = distributed.Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise OSError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
        except ValueError as exc:
            raise InputError(f"{{option}}: {one_line(exc)}", option=("scheduler", scheduler)) from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = distributed.LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client = distributed.Client(cluster, set_as_default=False)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _failure_of(exc) -> str:
    name = type(exc).__name__
    if name == "KilledWorker":
        return (f"the worker processing it died each time it was tried ({name}: {exc}); the file may "
                f"crash or exhaust the memory of a worker")
    if name == "CancelledError":
        return "cancelled (the cluster lost the task, or the scheduler went away)"
    return f"{name}: {exc}"


def _progress_line(done: int, total: int, t: _Task) -> str:
    r = t.result
    if r["status"] == "done":
        what = f"{r['samples']} samples in {r['seconds']:.2f} s -> {t.shown}"
    else:
        what = r["reason"]
    return f"coahrs batch: [{done}/{total}] {r['status']} {t.label}: {what}"


def _table(tasks: List[_Task], seconds: float, where: str) -> str:
    rows = [("file", "status", "samples", "seconds", "output / reason")]
    for t in tasks:
        r = t.result
        samples = "-" if r.get("samples") is None else str(r["samples"])
        secs = "-" if r.get("seconds") is None else f"{r['seconds']:.2f}"
        last = t.shown if r["status"] != "failed" else r["reason"]
        rows.append((t.label, r["status"], samples, secs, last))
    w = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = [f"  {a:<{w[0]}}  {b:<{w[1]}}  {c:>{w[2]}}  {d:>{w[3]}}  {e}" for a, b, c, d, e in rows]
    counts = _counts(tasks)
    lines.append(f"{len(tasks)} file{'s' if len(tasks) != 1 else ''}: {counts['done']} done, {counts['skipped']} "
                 f"skipped, {counts['failed']} failed, in {seconds:.1f} s ({where})")
    return "\n".join(lines)


def _counts(tasks) -> dict:
    counts = {"done": 0, "skipped": 0, "failed": 0}
    for t in tasks:
        counts[t.result["status"]] += 1
    return counts


def run_batch(inputs, output_dir, *, reading: ReadOptions | None = None, estimation: EstimationOptions | None = None,
              outputs: OutputOptions | None = None, output_format: str | None = None, workers: int | None = None,
              scheduler: str | None = None, summary_json=None, force: bool = False, keep_tree: bool = False,
              command_line=None, debug: bool = False, spell=None, model=None, joints=None) -> int:
    """``coahrs batch``: :func:`coahrs.pipeline.run_file` on every input, in parallel on Dask.

    Parameters
    ----------
    inputs : sequence of str or os.PathLike
        The recordings (the same file twice is done once); with ``model``, the session folders.
    output_dir : str or os.PathLike
        The folder of the outputs ``STEM.SUFFIX`` (made if missing).
    reading, estimation, outputs : optional
        The options of :func:`coahrs.pipeline.run_file`, the same for every file.
    output_format : {"parquet", "csv", "h5"}, optional
        Format of the orientation files (see :data:`OUTPUT_FORMATS`; default parquet); joints
        files are CSV.
    workers : int, optional
        Worker processes of the local cluster (default: the number of CPUs, at most one per file).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask cluster to run on instead.
    summary_json : str or os.PathLike, optional
        Where to write the summary (default: ``output_dir/summary.json``).
    force : bool
        Process every file, even those whose output is complete and up to date.
    keep_tree : bool
        Write each output in the folders of its input below the inputs' common folder.
    command_line : sequence of str, optional
        The command, recorded in the summary.
    debug : bool
        Print the traceback of a file's internal error.
    spell : callable, optional
        ``spell(keyword, example) -> str``: how the messages name an option (see
        :func:`coahrs.errors.classify`); the command line passes its own.
    model : str or os.PathLike, optional
        A body model file (TOML): every input is then a session folder, estimated by
        :func:`coahrs.joints_pipeline.run_joints` (the files read with ``reading``; the variant, frame and
        parameters of ``estimation``) to ``output_dir/FOLDER.csv``.
    joints : dict, optional
        With ``model``: the calibration options of :func:`coahrs.joints_pipeline.run_joints`
        (``calibration``, ``pose``, ``forward``, ``static_window_s``, ``mountings``, ``clock``).

    Returns
    -------
    int
        The exit status: 0 when every file is done or skipped, 1 when any failed.

    Raises
    ------
    UsageError
        A bad option, two inputs writing the same output, or no dask.distributed (nothing is
        processed).
    """
    t0 = time.perf_counter()
    reading = reading if reading is not None else ReadOptions()
    estimation = estimation if estimation is not None else EstimationOptions()
    outputs = outputs if outputs is not None else OutputOptions()
    if model is None and joints is not None:
        raise UsageError("{option}: the calibration options need a body model", option=("model", None))
    if output_format is None:
        output_format = "parquet" if model is None else "csv"
    if model is not None and output_format != "csv":
        raise UsageError("{option}: joints files are CSV", option=("output_format", output_format))
    if output_format not in OUTPUT_FORMATS:
        raise UsageError(f"{{option}}: choose from {', '.join(OUTPUT_FORMATS)}", option=("output_format", output_format))
    suffix = OUTPUT_FORMATS[output_format]
    outdir = Path(output_dir)
    if outdir.exists() and not outdir.is_dir():
        raise UsageError(f"{{option}}: not a folder", option=("output_dir", str(outdir)))
    tasks = _plan(inputs, outdir, suffix, keep_tree)
    session_spec = None
    if model is not None:
        from .body import load_model

        load_model(model)                    # a broken model fails the batch, not each session
        session_spec = {"model": os.path.abspath(model), "read_options": reading.reader_kwargs(),
                        "options": {**(joints or {}), "variant": estimation.variant,
                                    "frame": estimation.frame or "NED", **dict(estimation.params)}}
    key, options = _options_key(reading, estimation, outputs, output_format, session_spec)
    summary_path = Path(summary_json) if summary_json else outdir / "summary.json"
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(f"coahrs batch runs on Dask: {_INSTALL_HINT}") from None
    outdir.mkdir(parents=True, exist_ok=True)
    todo = []
    for t in tasks:
        doc = None if force else _complete(t, key)
        if doc is not None:
            t.result = {"status": "skipped", "reason": "complete: output, input and options unchanged",
                        "samples": doc.get("samples"), "seconds": doc.get("seconds"), "exit": EXIT_OK,
                        "warnings": [], "summary": doc.get("summary")}
        elif model is not None and not os.path.isdir(t.input):
            msg = f"{t.label}: no such folder" if not os.path.exists(t.input) else f"{t.label}: a file, not a session folder"
            t.result = {"status": "failed", "reason": msg, "exit": EXIT_INPUT, "samples": None,
                        "seconds": None, "warnings": []}
        elif model is None and not os.path.isfile(t.input):
            msg = f"{t.label}: no such file" if not os.path.exists(t.input) else f"{t.label}: is a folder, not a file"
            t.result = {"status": "failed", "reason": msg, "exit": EXIT_INPUT, "samples": None,
                        "seconds": None, "warnings": []}
        else:
            todo.append(t)
    total, finished = len(tasks), 0
    skipped = sum(1 for t in tasks if t.result.get("status") == "skipped")
    if skipped:
        finished += skipped
        print(f"coahrs batch: [{finished}/{total}] skipped {skipped} complete file{'s' if skipped != 1 else ''} "
              f"(output, input and options unchanged; --force to redo)", file=sys.stderr)
    for t in tasks:
        if t.result.get("status") == "failed":
            finished += 1
            print(_progress_line(finished, total, t), file=sys.stderr)
    where = f"scheduler {scheduler}" if scheduler else None
    if todo:
        workers = min(workers or os.cpu_count() or 1, len(todo))
        where = where or f"local cluster of {workers} worker process{'es' if workers != 1 else ''}"
        with contextlib.ExitStack() as stack:
            try:
                client = stack.enter_context(dask_client(scheduler, workers))
            except ImportError as exc:
                raise UsageError(f"coahrs batch: {exc}") from None
            from distributed import as_completed

            futures = {}
            for t in todo:
                spec = {"input": t.input, "output": t.output, "reading": reading, "estimation": estimation,
                        "outputs": outputs, "joints": session_spec, "key": key, "options": options, "spell": spell}
                fut = client.submit(process_file, spec, pure=False,
                                    priority=_stat(t.input)["size"],        # the big files first
                                    key=f"coahrs-batch-{Path(t.input).name}-{os.urandom(4).hex()}")
                futures[fut] = t
            for fut in as_completed(list(futures), loop=client.loop):
                t = futures.pop(fut)
                try:
                    t.result = fut.result()
                    # Forget the result on the cluster: a worker that dies later must not make the
                    # scheduler compute (and write) this file again.
                    fut.release()
                    t.result.update(reason=t.as_given(t.result.get("reason")),
                                    summary=t.as_given(t.result.get("summary")),
                                    warnings=[t.as_given(w) for w in t.result.get("warnings") or []])
                except Exception as exc:        # the task itself never raises: the cluster failed it
                    t.result = {"status": "failed", "reason": _failure_of(exc), "exit": EXIT_INPUT,
                                "samples": None, "seconds": None, "warnings": []}
                finished += 1
                print(_progress_line(finished, total, t), file=sys.stderr, flush=True)
                if debug and t.result.get("traceback"):
                    print(t.result["traceback"], file=sys.stderr, end="")
                for w in t.result.get("warnings") or []:
                    print(f"coahrs batch: warning: {t.label}: {w}", file=sys.stderr)
        _remove_stale_temporaries(todo)
    seconds = time.perf_counter() - t0
    if not todo:
        where = "nothing to compute"
    doc = {"format": SUMMARY_FORMAT, "version": FORMAT_VERSION,
           "command": None if command_line is None else list(command_line), "output_dir": str(outdir.resolve()), "where": where,
           "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "seconds": seconds,
           "counts": _counts(tasks), "options": options,
           "files": [{"input": t.label, "path": t.input, "output": t.output, "sidecar": t.sidecar,
                      "status": t.result["status"], "reason": t.result.get("reason"),
                      "samples": t.result.get("samples"), "seconds": t.result.get("seconds"),
                      "warnings": t.result.get("warnings") or [], "summary": t.result.get("summary")}
                     for t in tasks]}
    _write_json(summary_path, doc)
    print(_table(tasks, seconds, where))
    print(f"wrote {summary_path}")
    return EXIT_INPUT if doc["counts"]["failed"] else EXIT_OK
