"""Fuzz the C core's update and batch entry points with libFuzzer (core/fuzz/fuzz_observer.c).

What runs: the harness in both precisions (fuzz_observer_double, fuzz_observer_float), built by
CMake with clang -fsanitize=fuzzer,address,undefined (-DCOAHRS_FUZZ=ON), first over the committed
inputs once each (the seed corpus core/fuzz/corpus and every past crash in core/fuzz/regressions),
then fuzzing from those inputs, both harnesses side by side (the machine has two cores):

- by default, deterministically: ``-seed=1 -runs=COAHRS_FUZZ_RUNS`` (default 4 000 inputs each,
  about 40 s on two cores at some 10 ms an input; 10 000 took 97 s and 6 000 58 s of a suite that
  must stay under 10 minutes: CI91's pytest took 623 s), so that the suite's verdict is the same on
  every run; the explore profile below is where the fuzzing's breadth is;
- with ``COAHRS_FUZZ=explore``: libFuzzer's own random seed, for ``COAHRS_FUZZ_SECONDS`` each
  (default 600). Run it before saying an issue is resolved.

Passes when libFuzzer exits 0 and leaves no crash-*, leak-*, timeout-* or oom-* file: any property
violation (see the top of fuzz_observer.c) aborts.

A crash found here: copy the crash-* file into core/fuzz/regressions/ (the test replays it from
then on) and reproduce with `build/fuzz/fuzz_observer_double core/fuzz/regressions/FILE`.

Skipped, with the reason, when clang or its libFuzzer runtime is missing (Debian:
apt-get install clang libclang-rt-dev; .ci/run installs them).
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FUZZ = ROOT / "core" / "fuzz"
PRECISIONS = ("double", "float")


EXPLORE = os.environ.get("COAHRS_FUZZ", "") == "explore"


def _budget():
    """libFuzzer's options for how much to fuzz, and a description for the log."""
    if EXPLORE:
        seconds = max(1, int(os.environ.get("COAHRS_FUZZ_SECONDS", "600")))
        return [f"-max_total_time={seconds}"], seconds + 120, f"explore, {seconds} s"
    runs = max(1, int(os.environ.get("COAHRS_FUZZ_RUNS", "4000")))
    # No time limit: the same inputs on every run, however fast the machine (about 10 ms an input).
    return ["-seed=1", f"-runs={runs}"], 3600, f"seed 1, {runs} runs"


def _inputs():
    files = []
    for folder in (FUZZ / "corpus", FUZZ / "regressions"):
        files += sorted(p for p in folder.glob("*") if p.is_file() and p.suffix not in (".md", ".txt"))
    return files


@pytest.fixture(scope="module")
def harnesses(tmp_path_factory):
    cmake = shutil.which("cmake")
    clang = shutil.which("clang")
    if cmake is None:
        pytest.skip("cmake not installed (pip install cmake ninja, or the test extra)")
    if clang is None:
        pytest.skip("clang not installed (Debian: apt-get install clang libclang-rt-dev)")
    tmp = tmp_path_factory.mktemp("fuzz")
    probe = tmp / "probe.c"
    probe.write_text("#include <stddef.h>\n#include <stdint.h>\n"
                     "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
                     "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
    link = subprocess.run([clang, "-fsanitize=fuzzer,address,undefined", str(probe), "-o", str(tmp / "probe")],
                          capture_output=True, text=True)
    if link.returncode != 0:
        pytest.skip("clang cannot link -fsanitize=fuzzer,address,undefined (libFuzzer runtime missing; "
                    f"Debian: apt-get install libclang-rt-dev): {link.stderr.strip()[:300]}")
    build = tmp / "build"
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    targets = [f"fuzz_observer_{p}" for p in PRECISIONS]
    for cmd in ([cmake, "-S", str(ROOT / "core"), "-B", str(build), *generator, f"-DCMAKE_C_COMPILER={clang}",
                 "-DCOAHRS_FUZZ=ON", "-DCOAHRS_BUILD_TESTS=OFF", "-DCOAHRS_WARNINGS_AS_ERRORS=ON"],
                [cmake, "--build", str(build), "--parallel", "2", "--target", *targets]):
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, f"{' '.join(cmd)} failed:\n{run.stdout[-4000:]}\n{run.stderr[-4000:]}"
    return {p: build / f"fuzz_observer_{p}" for p in PRECISIONS}


def _env():
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "halt_on_error=1:detect_leaks=1"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    return env


def _diagnosis(text):
    """The harness's own report (property, sample, state) or the sanitizer's, without stack traces."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "fuzz property violated" in line or "ERROR: AddressSanitizer" in line or "runtime error:" in line:
            return "\n".join(lines[i:i + 8])
    return "\n".join(lines[-20:])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_fuzz_corpus_and_regressions_replay_cleanly(harnesses, precision):
    """Every committed input (seeds and past crashes) once through the libFuzzer binary, one by one."""
    inputs = _inputs()
    assert inputs, "core/fuzz/corpus is empty"
    failures = []
    for path in inputs:
        run = subprocess.run([str(harnesses[precision]), str(path)], capture_output=True, text=True,
                             timeout=120, env=_env())
        if run.returncode != 0 or f"Executed {path}" not in run.stderr:
            failures.append(f"{path.relative_to(ROOT)} (exit {run.returncode}):\n{_diagnosis(run.stderr)}")
    assert not failures, (f"fuzz_observer_{precision} fails on {len(failures)} of {len(inputs)} committed inputs "
                          "(see core/fuzz/regressions/README.md):\n\n" + "\n\n".join(failures))


def test_fuzz_observer_from_the_committed_inputs(harnesses, tmp_path):
    """Both harnesses fuzz side by side from the seeds and the regressions (deterministic by default,
    random with COAHRS_FUZZ=explore): exit 0, no crash files."""
    budget, wait_s, what = _budget()
    procs = {}
    for precision in PRECISIONS:
        work = tmp_path / precision
        corpus = work / "corpus"
        artifacts = work / "artifacts"
        corpus.mkdir(parents=True)
        artifacts.mkdir()
        for path in _inputs():
            shutil.copy(path, corpus / path.name)  # the fuzzer adds to its corpus: work on a copy
        log = open(work / "fuzz.log", "w")
        cmd = [str(harnesses[precision]), *budget, "-timeout=10", "-rss_limit_mb=1024",
               "-print_final_stats=1", f"-artifact_prefix={artifacts}/", str(corpus)]
        procs[precision] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env()), log, work)
    failures = []
    for precision, (proc, log, work) in procs.items():
        try:
            rc = proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        log.close()
        text = (work / "fuzz.log").read_text(errors="replace")
        stats = [line for line in text.splitlines() if line.startswith(("stat::", "Done "))]
        seed = next((line for line in text.splitlines() if "Seed:" in line), "")
        print(f"fuzz_observer_{precision}, {what} ({seed.strip()}): " + "; ".join(stats))
        crashes = sorted(p.name for p in (work / "artifacts").iterdir())
        if rc != 0 or crashes:
            failures.append(f"fuzz_observer_{precision}: exit {rc}, artifacts {crashes} in {work / 'artifacts'} "
                            f"(copy them into core/fuzz/regressions/):\n{_diagnosis(text)}")
    assert not failures, "\n".join(failures)
