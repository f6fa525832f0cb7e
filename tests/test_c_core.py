"""Build the C core on its own (no Python) and run its CTest unit tests, double and float."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_c_core_builds_standalone_and_its_ctest_suite_passes(tmp_path):
    cmake = shutil.which("cmake")
    ctest = shutil.which("ctest")
    if cmake is None or ctest is None:
        pytest.skip("cmake/ctest not installed (pip install cmake ninja, or the test extra)")
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    build = tmp_path / "core"
    for cmd in ([cmake, "-S", str(ROOT / "core"), "-B", str(build), *generator],
                [cmake, "--build", str(build)],
                [ctest, "--test-dir", str(build), "--output-on-failure"]):
        run = subprocess.run(cmd, capture_output=True, text=True)
        assert run.returncode == 0, f"{' '.join(cmd)} failed:\n{run.stdout}\n{run.stderr}"
    # Every unit test ran in both precisions, plus the no-heap check.
    assert "100% tests passed" in run.stdout
    for name in ("quaternion_double", "quaternion_float", "lma_double", "lma_float",
                 "observer_double", "observer_float", "extended_double", "extended_float",
                 "joint_heading_double", "joint_heading_float", "core_no_heap_no_stdio"):
        assert name in run.stdout
