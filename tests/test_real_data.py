"""Real recordings: the shipped BROAD excerpt (always), and the BROAD trials when present."""

import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import coahrs
from coahrs import reference
from coahrs.io import example_recording, read_broad, read_orientation

ROOT = Path(__file__).resolve().parents[1]
BROAD = ROOT.parent / "shared" / "data" / "broad"
TRIALS = sorted(BROAD.glob("*.hdf5")) if BROAD.is_dir() else []
needs_broad = pytest.mark.skipif(not TRIALS, reason=f"BROAD trials not found in {BROAD} (not shipped with a clone)")


@pytest.fixture(scope="module")
def excerpt():
    return example_recording()


def test_shipped_excerpt_is_accurate(excerpt):
    q = coahrs.estimate(excerpt.gyr, excerpt.acc, excerpt.mag, rate_hz=excerpt.rate_hz, frame="ENU", variant="paper")
    s = coahrs.error_summary(q, excerpt.reference, excerpt.mask)
    assert np.all(np.isfinite(q))
    assert s.total < 4.0 and s.inclination < 2.5


def test_c_core_matches_twin_on_recorded_data(excerpt):
    """The twin and the core agree on real data too (a few seconds: the twin is slow)."""
    sl = slice(7000, 8500)                       # movement starts near sample 7573
    dt = 1.0 / excerpt.rate_hz
    got = coahrs.estimate(excerpt.gyr[sl], excerpt.acc[sl], excerpt.mag[sl], rate_hz=excerpt.rate_hz, frame="ENU", variant="paper")
    d = coahrs.default_params(variant="paper")
    p = reference.ReferenceParams(frame="ENU", k_sat=d["k_sat"], k_lin=d["k_lin"], boundary_layer=d["boundary_layer"],
                                  lma_lambda=d["lma_lambda"], lma_alpha=d["lma_alpha"], mag_weight=d["mag_weight"])
    want, _ = reference.estimate(excerpt.gyr[sl], excerpt.acc[sl], excerpt.mag[sl], dt=dt, params=p)
    assert np.abs(got - want).max() < 1e-10


def test_chunked_with_saved_state_equals_one_pass_on_recorded_data(excerpt):
    one = coahrs.estimate(excerpt.gyr, excerpt.acc, excerpt.mag, rate_hz=excerpt.rate_hz, frame="ENU", variant="paper")
    obs = coahrs.Observer(excerpt.rate_hz, frame="ENU", variant="paper")
    parts = []
    for start in range(0, len(excerpt), 4000):
        sl = slice(start, start + 4000)
        parts.append(obs.process(excerpt.gyr[sl], excerpt.acc[sl], excerpt.mag[sl]))
        obs = pickle.loads(pickle.dumps(obs))    # as if the process had stopped and restarted
    np.testing.assert_array_equal(np.vstack(parts), one)


def test_quickstart_example_runs(tmp_path):
    out = tmp_path / "orientation.csv"
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), "-o", str(out)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    m = re.search(r"total\s+([\d.]+) deg", run.stdout)
    assert m and float(m.group(1)) < 4.0
    table = read_orientation(out)
    assert table["frame"] == "ENU"
    assert table["quat"].shape == (len(example_recording()), 4)
    np.testing.assert_allclose(np.linalg.norm(table["quat"], axis=1), 1.0, atol=1e-6)
    assert not list(tmp_path.glob("*.tmp"))


def test_readme_python_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)             # the example writes its output where it runs
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})


@needs_broad
@pytest.mark.parametrize("path", TRIALS, ids=[p.stem[:2] for p in TRIALS])
def test_broad_trial_finite_and_unit_norm(path):
    rec = read_broad(path)
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="paper")
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    q_ned = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="NED", variant="paper")
    # The same attitude in both frames, on real data.
    e = coahrs.attitude_errors(coahrs.ned_to_enu(q_ned), q).total
    assert np.degrees(e).max() < 1e-6


@needs_broad
def test_broad_benchmark_meets_the_paper_mode_target():
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import broad_accuracy
    finally:
        sys.path.pop(0)
    results = broad_accuracy.evaluate(BROAD, methods=["coahrs paper"])
    mean = broad_accuracy.mean_of(results["coahrs paper"])
    assert mean["total"] <= 5.0
