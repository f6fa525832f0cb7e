"""The ``coahrs`` command (``python -m coahrs``), run as a subprocess.

The shipped example recording (always) and one BROAD trial (where ``../shared/data/broad`` is
present): every subcommand's outputs, chunked = one pass to the last bit, the numbers of ``eval``
equal to ``bench/broad_accuracy.py``'s, exit codes and messages.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import coahrs
from coahrs.evaluation import evaluate
from coahrs.io import example_recording, read_orientation, read_recording, write_orientation, write_recording

ROOT = Path(__file__).resolve().parents[1]
BROAD = ROOT.parent / "shared" / "data" / "broad"
TRIAL = BROAD / "35_disturbed_attached_magnet_4cm.hdf5"
needs_broad = pytest.mark.skipif(not TRIAL.is_file(),
                                 reason=f"BROAD trial {TRIAL.name} not found in {BROAD} (not shipped with a clone)")
EXAMPLE = Path(coahrs.__file__).resolve().parent / "data" / "broad_07_excerpt.npz"
ERR = ("err_total_deg", "err_heading_deg", "err_inclination_deg")


def _check(r, expect):
    assert r.returncode == expect, f"exit {r.returncode} (expected {expect})\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    return r


def cli(*args, cwd=None, expect=0):
    """Run ``python -m coahrs ARGS``; check the exit status; return the CompletedProcess."""
    r = subprocess.run([sys.executable, "-m", "coahrs", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, env=dict(os.environ, MPLBACKEND="Agg"), timeout=300)
    return _check(r, expect)


class Launched:
    """``python -m coahrs ARGS`` started in the background; :meth:`result` waits for it."""

    def __init__(self, *args):
        self.args = [sys.executable, "-m", "coahrs", *map(str, args)]
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=dict(os.environ, MPLBACKEND="Agg"))
        self._done = None

    def result(self, expect=0):
        if self._done is None:
            out, err = self.proc.communicate(timeout=300)
            self._done = subprocess.CompletedProcess(self.args, self.proc.returncode, out, err)
        return _check(self._done, expect)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


def words(text):
    """The text with line breaks and runs of spaces as single spaces (the summary is wrapped)."""
    return " ".join(text.split())


def error_lines(r):
    return [line for line in r.stderr.splitlines() if line.strip()]


def estimate_of(rec, variant="paper", **kw):
    return coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame=rec.reference_frame, variant=variant,
                           **kw)


def assert_same_file_data(a, b):
    """Two orientation files hold the same numbers, to the last bit."""
    assert a["frame"] == b["frame"]
    keys = sorted(k for k in a if isinstance(a[k], np.ndarray))
    assert keys == sorted(k for k in b if isinstance(b[k], np.ndarray))
    for k in keys:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def assert_png(path):
    assert Path(path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path


def assert_svg(path):
    head = Path(path).read_bytes()[:400].lstrip()
    assert head.startswith(b"<?xml") or head.startswith(b"<svg"), path
    assert b"<svg" in Path(path).read_bytes()[:2000], path


def assert_self_contained_html(path):
    html = Path(path).read_text(encoding="utf-8")
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:2000].lower()
    # No resource fetched from elsewhere: every src= is inline data, no external stylesheet or import.
    for m in re.finditer(r"""\bsrc\s*=\s*["']([^"']*)["']""", html, re.I):
        assert m.group(1).startswith("data:"), f"external resource {m.group(1)[:80]!r}"
    for m in re.finditer(r"<link\b[^>]*>", html, re.I):
        assert not re.search(r"""href\s*=\s*["'](https?:)?//""", m.group(0), re.I), m.group(0)
    assert not re.search(r"""url\(\s*["']?(https?:)?//""", html, re.I)
    assert not re.search(r"@import", html, re.I)
    return html


@pytest.fixture(scope="module")
def example():
    return example_recording()


@pytest.fixture(scope="module")
def short_npz(tmp_path_factory, example):
    """The first 2000 samples of the example (with its reference) as a recording file."""
    path = tmp_path_factory.mktemp("short") / "short.npz"
    write_recording(path, example.slice(0, 2000))
    return path


@pytest.fixture(scope="module", autouse=True)
def slow(tmp_path_factory, example, short_npz):
    """The commands that draw figures (a few seconds of matplotlib each), started together when the
    module starts so that they run beside the other tests: ``(folder, {name: Launched})``."""
    d = tmp_path_factory.mktemp("slow")
    est = d / "short-estimate.parquet"
    write_orientation(est, quat=estimate_of(read_recording(short_npz)), frame="ENU", rate_hz=example.rate_hz)
    jobs = {
        "demo": Launched("demo", "-o", d / "demo"),
        "plot": Launched("plot", est, "--reference", short_npz, "-o", d / "figs", "--image-format", "svg"),
        "bode": Launched("bode", "--set", "k_lin=0.5", "--inclination-deg", 45, "-o", d / "bode.svg"),
    }
    if TRIAL.is_file():
        jobs["broad plot"] = Launched("plot", TRIAL, "-o", d / "broad-figs")
        jobs["broad report"] = Launched("report", TRIAL, "-o", d / "report.html", "--title", "Trial 35 check",
                                        "--variant", "paper")
    yield d, jobs
    for job in jobs.values():
        job.stop()


# ------------------------------------------------------------------------------------------------
# Help
# ------------------------------------------------------------------------------------------------


def test_help_lists_commands_and_examples():
    r = cli("--help")
    for cmd in ("run", "eval", "plot", "report", "bode", "demo"):
        assert re.search(rf"^\s+{cmd}\s", r.stdout, re.M), cmd
    assert "examples:" in r.stdout and "coahrs demo" in r.stdout
    r = cli("run", "--help")
    assert r.stdout.startswith("usage: coahrs run")
    for opt in ("--format", "--frame", "--rate", "--gyr-unit", "--acc-unit", "--repeated-times", "--no-mag", "--params",
                "--set", "--initial-quat", "--initial-gyr-bias", "--chunk-samples", "--debug"):
        assert opt in r.stdout, opt
    assert "k_sat" in r.stdout and "examples:" in r.stdout


# ------------------------------------------------------------------------------------------------
# The shipped example (no BROAD needed)
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["extended", "offline"])
def test_run_starts_from_the_given_gyro_bias_as_the_library_does(tmp_path, example, variant):
    bias = (0.4, -0.25, 0.1)
    cli("run", EXAMPLE, "-o", tmp_path / "b.csv", "--variant", variant, "--initial-gyr-bias=" + ",".join(map(str, bias)))
    got = read_orientation(tmp_path / "b.csv")["quat"]
    np.testing.assert_array_max_ulp(got, estimate_of(example, variant, initial_gyr_bias_dps=bias), maxulp=1)
    assert np.max(np.abs(got - estimate_of(example, variant))) > 1e-6   # it does start from it


def test_run_example_equals_estimate_and_chunked_equals_one_pass(tmp_path, example):
    one = tmp_path / "one.h5"
    r = cli("run", EXAMPLE, "-o", one, "--variant", "paper")
    out = words(r.stdout)
    assert f"{len(example)} samples" in out and "no gaps" in out and "SATURATED" in out
    cli("run", EXAMPLE, "-o", tmp_path / "chunked.parquet", "--chunk-samples", 1000, "--variant", "paper")
    cli("run", EXAMPLE, "-o", tmp_path / "one.csv", "--variant", "paper")
    a = read_orientation(one)
    assert_same_file_data(a, read_orientation(tmp_path / "chunked.parquet"))
    assert a["frame"] == "ENU"                                       # the reference's frame by default
    q = estimate_of(example)
    np.testing.assert_array_equal(a["quat"], q)
    np.testing.assert_array_equal(a["time_s"], np.arange(len(example)) / example.rate_hz)
    np.testing.assert_array_equal(a["euler_deg"], coahrs.euler_from_quat(q))
    # errors: finite exactly where the reference is, and those of coahrs.metrics
    has_ref = np.all(np.isfinite(example.reference), axis=1)
    e = coahrs.attitude_errors(q, example.reference)
    for name, want in zip(ERR, (e.total, e.heading, e.inclination)):
        assert np.array_equal(np.isfinite(a[name]), has_ref), name
        np.testing.assert_array_equal(a[name], np.degrees(want))
    # CSV: full precision as written (17 significant digits), so at most one unit in the last place
    c = read_orientation(tmp_path / "one.csv")
    np.testing.assert_array_max_ulp(c["quat"], q, maxulp=1)
    assert not list(tmp_path.glob(".*.tmp")) and not list(tmp_path.glob("*.tmp"))


def test_run_uses_timestamps_reports_gaps_and_chunks_exactly(tmp_path, example):
    n = 3000
    t = np.arange(n) / example.rate_hz
    t[1800:] += 0.25                                                 # one gap of a quarter second
    path = tmp_path / "with_time.csv"
    data = np.column_stack([t, example.gyr[:n], example.acc[:n], example.mag[:n]])
    np.savetxt(path, data, delimiter=",", fmt="%.17g",
               header="time_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2,mag_x_uT,mag_y_uT,"
                      "mag_z_uT", comments="")                   # units declared: 10 s of near rest do not tell them
    r = cli("run", path, "-o", tmp_path / "one.parquet", "--frame", "enu", "--variant", "paper")
    out = words(r.stdout)
    assert "time steps from the timestamps" in out
    assert "1 gap " in out and "sample 1800" in out
    cli("run", path, "-o", tmp_path / "chunked.parquet", "--frame", "ENU", "--chunk-samples", 1000, "--variant", "paper")
    a = read_orientation(tmp_path / "one.parquet")
    assert_same_file_data(a, read_orientation(tmp_path / "chunked.parquet"))
    rec = read_recording(path)
    want = coahrs.estimate(rec.gyr, rec.acc, rec.mag, timestamps_s=rec.t_s, frame="ENU", variant="paper")
    np.testing.assert_array_equal(a["quat"], want)
    np.testing.assert_array_equal(a["time_s"], rec.t_s)
    assert not any(k.startswith("err_") for k in a)                   # no reference: no error columns


def test_run_offline_with_timestamps_equals_estimate_in_any_chunking(tmp_path, example):
    """--variant offline joins the chunks and uses the recording's own time steps (a gap included)."""
    n = 3000
    t = np.arange(n) / example.rate_hz
    t[1800:] += 0.25
    path = tmp_path / "with_time.csv"
    data = np.column_stack([t, example.gyr[:n], example.acc[:n], example.mag[:n]])
    np.savetxt(path, data, delimiter=",", fmt="%.17g",
               header="time_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2,mag_x_uT,mag_y_uT,"
                      "mag_z_uT", comments="")                   # units declared: 10 s of near rest do not tell them
    cli("run", path, "-o", tmp_path / "off.parquet", "--frame", "ENU", "--variant", "offline",
        "--chunk-samples", 700)
    rec = read_recording(path)
    want = coahrs.estimate(rec.gyr, rec.acc, rec.mag, timestamps_s=rec.t_s, frame="ENU", variant="offline")
    np.testing.assert_array_equal(read_orientation(tmp_path / "off.parquet")["quat"], want)


def test_eval_example_json_equals_evaluation(example):
    r = cli("eval", EXAMPLE, "--json", "--convergence-deg", 3, "--variant", "paper")
    got = json.loads(r.stdout)
    ev = evaluate(estimate_of(example), example.reference, mask=example.mask,
                  t_s=np.arange(len(example)) / example.rate_hz, convergence_deg=3.0).as_dict()
    for k, v in ev.items():
        assert got[k] == v, k
    s = coahrs.error_summary(estimate_of(example), example.reference, example.mask)
    assert (got["total_rmse_deg"], got["heading_rmse_deg"], got["inclination_rmse_deg"]) == \
        (s.total, s.heading, s.inclination)
    assert got["estimate"] == str(EXAMPLE) and got["frame"] == "ENU"


def test_demo_writes_report_and_orientation_and_prints_table(slow, example):
    d, jobs = slow
    r = jobs["demo"].result()
    s = coahrs.error_summary(estimate_of(example, variant="extended"), example.reference, example.mask)
    assert re.search(rf"total RMSE\s+{s.total:.3f} deg", r.stdout), r.stdout
    assert re.search(rf"heading RMSE\s+{s.heading:.3f} deg", r.stdout)
    assert re.search(rf"inclination RMSE\s+{s.inclination:.3f} deg", r.stdout)
    html = d / "demo" / "coahrs-demo-report.html"
    csv = d / "demo" / "coahrs-demo-orientation.csv"
    assert str(html) in r.stdout and str(csv) in r.stdout
    assert_self_contained_html(html)
    o = read_orientation(csv)
    assert o["frame"] == "ENU" and all(k in o for k in ERR)
    np.testing.assert_array_max_ulp(o["quat"], estimate_of(example, variant="extended"), maxulp=1)


def test_plot_orientation_file_against_reference(slow):
    d, jobs = slow
    r = jobs["plot"].result()
    paths = [Path(p) for p in r.stdout.split()]
    assert sorted(p.name for p in paths) == ["short-estimate-euler.svg", "short-estimate-quaternions.svg",
                                             "short-estimate-sensors.svg"]
    for p in paths:
        assert p.parent == d / "figs"
        assert_svg(p)


def test_bode_prints_the_loop_gains(slow, tmp_path):
    d, jobs = slow
    r = jobs["bode"].result()
    fig = d / "bode.svg"
    g = coahrs.loop_gains(inclination_deg=45.0, k_lin=0.5)
    rows = re.findall(r"^\s+(heading|tilt 1|tilt 2)\s+(\S+)\s+(\S+)\s*$", r.stdout, re.M)
    assert [row[0] for row in rows] == ["heading", "tilt 1", "tilt 2"]
    assert [row[1] for row in rows] == [f"{v:.6g}" for v in g.crossover_linear_hz]
    assert [row[2] for row in rows] == [f"{v:.6g}" for v in g.crossover_hz]
    assert_svg(fig) and f"wrote {fig}" in r.stdout
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"k_sat": 0.01, "k_lin": 0.2, "lma_lambda": 0.5}))
    r = cli("bode", "--params", params, "--set", "k_lin=0.3", "--json", "-o", "")
    got = json.loads(r.stdout)
    g = coahrs.loop_gains(k_sat=0.01, k_lin=0.3, lma_lambda=0.5)          # --set overrides the file
    assert got["crossover_hz"] == [float(v) for v in g.crossover_linear_hz]
    assert got["crossover_inside_layer_hz"] == [float(v) for v in g.crossover_hz]
    assert got["axes"][0] == "heading" and got["figure"] is None


# ------------------------------------------------------------------------------------------------
# Exit codes and messages
# ------------------------------------------------------------------------------------------------


def test_missing_input_is_exit_1_with_one_line(tmp_path):
    r = cli("run", tmp_path / "nope.csv", "-o", tmp_path / "out.csv", expect=1)
    assert error_lines(r) == [f"coahrs: error: {tmp_path / 'nope.csv'}: no such file"]
    assert not (tmp_path / "out.csv").exists()


def test_corrupt_csv_is_exit_1_with_line_and_column(tmp_path, example):
    path = tmp_path / "bad.csv"
    rows = ["gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z"]
    rows += [",".join(repr(float(v)) for v in np.r_[example.gyr[i], example.acc[i]]) for i in range(50)]
    parts = rows[7].split(",")
    parts[4] = "oops"                                                # line 8 of the file, column acc_y
    rows[7] = ",".join(parts)
    path.write_text("\n".join(rows) + "\n")
    r = cli("run", path, "--rate", 100, "-o", tmp_path / "out.parquet", expect=1)
    lines = error_lines(r)
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(f"coahrs: error: {path}:8:acc_y:") and "oops" in lines[0]
    assert not (tmp_path / "out.parquet").exists() and not list(tmp_path.glob(".*.tmp"))


def test_usage_errors_are_exit_2(tmp_path):
    r = cli("run", EXAMPLE, "-o", tmp_path / "o.csv", "--set", "k_foo=1", expect=2)
    assert error_lines(r) == [error_lines(r)[0]] and "k_foo" in r.stderr and "Traceback" not in r.stderr
    r = cli("eval", EXAMPLE, "--variant", "paper", "--set", "k_lin=-1", expect=2)
    assert "k_lin" in r.stderr and "Traceback" not in r.stderr
    cli("run", EXAMPLE, "-o", tmp_path / "o.csv", "--format", "matlab", expect=2)
    assert not (tmp_path / "o.csv").exists()
    est = tmp_path / "est.h5"
    write_orientation(est, quat=np.tile([1.0, 0, 0, 0], (10, 1)), frame="NED", rate_hz=100.0)
    r = cli("eval", est, expect=2)                                   # an orientation file needs --reference
    assert "--reference" in r.stderr and len(error_lines(r)) == 1


def test_debug_shows_the_traceback_before_or_after_the_command(tmp_path):
    missing = tmp_path / "nope.hdf5"
    for args in (("--debug", "eval", missing), ("eval", missing, "--debug")):
        r = cli(*args, expect=1)
        assert "Traceback (most recent call last)" in r.stderr
        assert r.stderr.rstrip().splitlines()[-1] == f"coahrs: error: {missing}: no such file"


def test_unit_warning_is_one_line(tmp_path, example):
    path = tmp_path / "in_g.csv"
    data = np.column_stack([example.gyr[:500], example.acc[:500] / 9.80665])
    # (the gyroscope's unit in the names: 500 samples of near rest do not tell it)
    np.savetxt(path, data, delimiter=",", header="gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x,acc_y,acc_z", comments="")
    # an explicit unit the data contradict is trusted, with a warning (an undeclared one is inferred)
    r = cli("run", path, "--rate", example.rate_hz, "-o", tmp_path / "o.parquet", "--no-mag", "--acc-unit", "m/s2")
    warn = [line for line in error_lines(r) if line.startswith("coahrs: warning:")]
    # the fix in command-line terms (UnitWarning.option is ("acc_unit", "g"), spelled by the CLI)
    assert len(warn) == 1 and "--acc-unit g" in warn[0] and "acc_unit=" not in warn[0]
    assert error_lines(r) == warn                                    # nothing else on stderr
    assert "without magnetometer" in words(r.stdout)


# ------------------------------------------------------------------------------------------------
# One BROAD trial
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def broad_rec():
    return read_recording(TRIAL)


@pytest.fixture(scope="module")
def broad_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("broad") / "trial.parquet"
    r = cli("run", TRIAL, "-o", out, "--variant", "paper")
    return out, r


@pytest.fixture(scope="module")
def bench_numbers(tmp_path_factory):
    """``bench/broad_accuracy.py``'s numbers for the trial (its own code, on a folder with the trial only)."""
    spec = importlib.util.spec_from_file_location("broad_accuracy", ROOT / "bench" / "broad_accuracy.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    folder = tmp_path_factory.mktemp("one_trial")
    (folder / TRIAL.name).symlink_to(TRIAL)
    return bench.evaluate(folder, methods=["coahrs paper"])["coahrs paper"][TRIAL.stem]


@needs_broad
def test_broad_run_equals_estimate(broad_run, broad_rec):
    out, r = broad_run
    assert f"{len(broad_rec)} samples" in words(r.stdout) and "estimated in ENU" in words(r.stdout)
    o = read_orientation(out)
    q = coahrs.estimate(broad_rec.gyr, broad_rec.acc, broad_rec.mag, rate_hz=broad_rec.rate_hz, frame="ENU", variant="paper")
    np.testing.assert_array_equal(o["quat"], q)
    has_ref = np.all(np.isfinite(broad_rec.reference), axis=1)
    assert not has_ref.all()                                         # the trial has occlusions
    for name in ERR:
        assert np.array_equal(np.isfinite(o[name]), has_ref), name


@needs_broad
def test_broad_eval_equals_bench(broad_run, bench_numbers):
    r = cli("eval", TRIAL, "--json", "--variant", "paper")
    got = json.loads(r.stdout)
    assert (got["total_rmse_deg"], got["heading_rmse_deg"], got["inclination_rmse_deg"]) == \
        (bench_numbers["total"], bench_numbers["heading"], bench_numbers["inclination"])
    # the orientation file written by run, against the trial: the same numbers
    r = cli("eval", broad_run[0], "--reference", TRIAL, "--json")
    again = json.loads(r.stdout)
    assert again["reference"] == str(TRIAL)
    for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg", "euler_rmse_deg", "n_samples"):
        assert again[k] == got[k], k
    r = cli("eval", TRIAL, "--variant", "paper")
    for label, key in (("total", "total"), ("heading", "heading"), ("inclination", "inclination")):
        assert re.search(rf"^{label} RMSE\s+{bench_numbers[key]:.3f} deg$", r.stdout, re.M), (label, r.stdout)
    assert re.search(r"^convergence \(< 5 deg\)\s+", r.stdout, re.M)


@needs_broad
def test_broad_plot_writes_pngs(slow):
    d, jobs = slow
    r = jobs["broad plot"].result()
    paths = [Path(p) for p in r.stdout.split()]
    assert sorted(p.name for p in paths) == [f"{TRIAL.stem}-{k}.png" for k in ("euler", "quaternions", "sensors")]
    for p in paths:
        assert p.parent == d / "broad-figs"
        assert_png(p)


@needs_broad
def test_broad_report_is_self_contained(slow, bench_numbers):
    d, jobs = slow
    r = jobs["broad report"].result()
    assert re.search(rf"^total RMSE\s+{bench_numbers['total']:.3f} deg$", r.stdout, re.M), r.stdout
    assert f"wrote {d / 'report.html'}" in r.stdout
    html = assert_self_contained_html(d / "report.html")
    assert "Trial 35 check" in html
