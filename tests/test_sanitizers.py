"""The C core's unit tests under AddressSanitizer + UndefinedBehaviorSanitizer, and under valgrind.

1. A separate build of core/ with -DCOAHRS_SANITIZE=ON (-fsanitize=address,undefined
   -fno-sanitize-recover=all, GCC or Clang: whichever CMake picks as cc) runs its whole CTest
   suite: the unit tests in both precisions, the replay of the fuzz corpus and regression inputs
   (core/fuzz) and two canaries proving that a heap overflow and a signed overflow are caught.
2. Every unit-test executable of a plain build (-O1 -g, as valgrind's manual recommends; the
   default -O0 build takes about three times as long under valgrind) runs under valgrind memcheck
   (--error-exitcode, --leak-check=full): no invalid access, no use of uninitialised values, no leak.
   Two at a time (the machine has two cores); about 70 s on an idle machine, most of it
   test_extended and test_observer.

Both builds live in pytest's tmp dir. Skipped, with the reason, when cmake, a C compiler with
the sanitizers or valgrind is missing (.ci/run installs valgrind).
"""

import concurrent.futures
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# valgrind's exit status when memcheck found an error (any non-zero status fails; this one tells a
# memcheck finding from a failing unit test, which exits 1).
MEMCHECK_EXIT = 97
# In double precision only: the code is the same source in both (COAHRS_USE_FLOAT changes the
# type and two thresholds of quaternion.h; no buffer, size or allocation depends on it), and under
# valgrind the float builds took 60 s of a suite that must stay under 10 minutes; ASan/UBSan run
# both precisions.
UNIT_TESTS = [f"test_{name}_double" for name in ("quaternion", "lma", "observer", "extended", "joint_heading")]


def _tools():
    cmake = shutil.which("cmake")
    ctest = shutil.which("ctest")
    if cmake is None or ctest is None:
        pytest.skip("cmake/ctest not installed (pip install cmake ninja, or the test extra)")
    return cmake, ctest


def _run(cmd, timeout=900, env=None):
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    assert run.returncode == 0, (f"{' '.join(map(str, cmd))} failed ({run.returncode}):\n"
                                 f"{run.stdout[-6000:]}\n{run.stderr[-6000:]}")
    return run


def _configure_and_build(cmake, build, *options):
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    _run([cmake, "-S", str(ROOT / "core"), "-B", str(build), *generator, *options])
    _run([cmake, "--build", str(build), "--parallel", "2"])


def test_c_core_unit_tests_pass_under_asan_and_ubsan(tmp_path):
    cmake, ctest = _tools()
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler")
    # Can this compiler link a sanitized program? (GCC needs libasan/libubsan, Clang its runtime.)
    probe = tmp_path / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    link = subprocess.run([cc, "-fsanitize=address,undefined", str(probe), "-o", str(tmp_path / "probe")],
                          capture_output=True, text=True)
    if link.returncode != 0:
        pytest.skip(f"{cc} cannot build with -fsanitize=address,undefined: {link.stderr.strip()[:300]}")

    build = tmp_path / "core-sanitize"
    t0 = time.monotonic()
    _configure_and_build(cmake, build, "-DCOAHRS_SANITIZE=ON")
    t_build = time.monotonic() - t0
    env = dict(os.environ)
    # Fatal on the first report; leaks count (LeakSanitizer is part of ASan on Linux).
    env["ASAN_OPTIONS"] = "abort_on_error=0:halt_on_error=1:detect_leaks=1:strict_string_checks=1"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    t0 = time.monotonic()
    run = subprocess.run([ctest, "--test-dir", str(build), "--output-on-failure", "-j", "2"],
                         capture_output=True, text=True, timeout=900, env=env)
    print(f"sanitizer build {t_build:.1f} s, ctest {time.monotonic() - t0:.1f} s")
    # A sanitizer report names itself ("ERROR: AddressSanitizer", "runtime error:"); fuzz_replay_*
    # failures are property violations of core/fuzz/regressions inputs (see its README.md).
    assert run.returncode == 0 and "100% tests passed" in run.stdout, (
        f"ctest in the sanitizer build failed ({run.returncode}):\n{run.stdout[-8000:]}\n{run.stderr[-3000:]}")
    for name in [t[len("test_"):] for t in UNIT_TESTS] + [
            "fuzz_replay_double", "fuzz_replay_float", "sanitizer_asan_canary", "sanitizer_ubsan_canary"]:
        assert name in run.stdout, f"{name} did not run in the sanitizer build:\n{run.stdout}"


def test_c_core_unit_tests_pass_under_valgrind(tmp_path):
    cmake, _ = _tools()
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed (Debian: apt-get install valgrind; .ci/run does)")
    build = tmp_path / "core-valgrind"
    # -O1 -g; warnings stay warnings: GCC's -Wmaybe-uninitialized, active only when optimising,
    # has false positives in test_lma.c that the default (-O0) build never sees.
    t0 = time.monotonic()
    _configure_and_build(cmake, build, "-DCMAKE_BUILD_TYPE=", "-DCMAKE_C_FLAGS=-O1 -g",
                         "-DCOAHRS_WARNINGS_AS_ERRORS=OFF")
    t_build = time.monotonic() - t0

    def memcheck(name):
        exe = build / name
        assert exe.is_file(), f"{exe} was not built"
        start = time.monotonic()
        run = subprocess.run([valgrind, "-q", "--tool=memcheck", f"--error-exitcode={MEMCHECK_EXIT}",
                              "--leak-check=full", "--errors-for-leak-kinds=definite,indirect", str(exe)],
                             capture_output=True, text=True, timeout=900)
        return name, run, time.monotonic() - start

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        # Longest first, so that the two workers finish together.
        order = sorted(UNIT_TESTS, key=lambda n: ("extended" not in n, "observer" not in n, n))
        results = list(pool.map(memcheck, order))
    print(f"valgrind build {t_build:.1f} s; " + ", ".join(f"{n} {t:.1f} s" for n, _, t in results))
    # To find where an uninitialised value comes from, rerun the failing one with --track-origins=yes.
    failures = [f"{name}: " + ("memcheck errors" if run.returncode == MEMCHECK_EXIT else
                               f"the unit test itself failed (exit {run.returncode}), no memcheck error") +
                f":\n{run.stdout[-3000:]}\n{run.stderr[-6000:]}"
                for name, run, _ in results if run.returncode != 0]
    assert not failures, "under valgrind:\n" + "\n".join(failures)
