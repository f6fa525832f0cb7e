"""bench/joint_accuracy.py, its simulator sections in the quick mode (short recordings, one seed): every
table has its rows, each coahrs figure next to VQF's from the same run, and the claims hold there."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench" / "joint_accuracy.py"
HAS_VQF = importlib.util.find_spec("vqf") is not None
NUMBER = r"[-+]?\d+\.\d+"


@pytest.fixture(scope="module")
def printed():
    r = subprocess.run([sys.executable, str(BENCH), "--quick", "--no-openaxes"], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def _row(text, label, method):
    """The numbers of the joint-angle table's row for ``method`` under ``label``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(label))
    for line in lines[start:]:
        cells = line[24:].split()
        if line[24:40].strip() == method:
            return [float(c) for c in re.findall(NUMBER, line[40:])], cells[-1]
    raise AssertionError(f"no row {method!r} under {label!r}:\n{text}")


def test_joint_angle_rows_for_each_convention_and_method(printed):
    methods = ["coahrs", "coahrs offline"] + (["vqf", "offline vqf"] if HAS_VQF else [])
    for label, dof in (("knee (hinge axis)", 1), ("elbow (2dof ZY)", 2), ("ankle (ball ankle)", 3)):
        for m in methods:
            numbers, within = _row(printed, label, m)
            assert len(numbers) == 3 + dof, (label, m, numbers)
            parent, child, relative, angles = numbers[0], numbers[1], numbers[2], numbers[3:]
            # the claim: joint angles as good as the two sensors' orientations
            assert relative <= parent + child and max(angles) <= parent + child and within == "yes", (label, m)


def test_calibration_rows_and_targets(printed):
    hinge = re.search(rf"^hinge axis \(Seel 2012\).*?({NUMBER})\s+({NUMBER})\s+2\s+0/1$", printed, re.M)
    assert hinge and float(hinge.group(2)) <= 2.0, printed
    for orientations in ["coahrs offline"] + (["offline vqf"] if HAS_VQF else []):
        two_dof = re.search(rf"^2-DoF axes \(Laidig 2022\).*{orientations} 6D\s+({NUMBER})\s+({NUMBER})\s+3\s+0/1$",
                            printed, re.M)
        assert two_dof and float(two_dof.group(2)) <= 3.0, printed
        pose = re.search(rf"^static pose .*{orientations} 9D\s+({NUMBER})\s+({NUMBER})\s+1\s+0/1$", printed, re.M)
        assert pose and float(pose.group(2)) <= 1.0, printed


def test_clock_offsets_within_one_sample(printed):
    for name in ("estimate_clock_offset", 'session, clock="estimate"'):
        row = re.search(rf"^seed \d+ {re.escape(name)}\s+(.*)$", printed, re.M)
        errors = [float(x) for x in row.group(1).split()]
        assert len(errors) == 3 and max(abs(e) for e in errors) < 1.0
    assert re.search(r"largest error 0\.\d\d samples; within one sample: yes", printed)
