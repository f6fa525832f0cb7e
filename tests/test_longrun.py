"""Long run, short: bench/longrun.py's code on 10⁶ samples (2.8 h at 100 Hz), chunked, state carried on.

The motion, sensor model and statistics are bench/longrun.py's (analytic smooth rotation up to
100 °/s, constant gyro bias (0.5, −0.8, 0.3) °/s, MTi noise; errors per decade of the sample
number). The full 10⁸-sample run and its figures are in docs/robustness.md. Bounds carry the values
measured on 2026-12-12 with the defaults (seed 0, chunks of 2.5·10⁵).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import coahrs

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = 1_000_000
CHUNK = 250_000

# Decades from 10³ samples on (after the start-up); deg.
PAPER_MAX_DEG = 4.5             # max total error per decade: measured 3.31, 3.39, 3.43 (10³, 10⁴, 10⁵ decades)
PAPER_RMS_DEG = 3.5             # RMS total per decade: measured 2.95-2.96
PAPER_GROWTH = 1.25             # last full decade's max / the 10³ decade's: measured 1.04
EXT_INCL_MAX_DEG = 3.5          # extended, max inclination error per decade: measured 2.47, 0.49, 1.28
EXT_HEAD_REQ_DEG = 20.0         # extended, max heading error per decade: measured 5.5, 2.9, 0.69 (was 90.1
                                # in the 10⁵ decade before the heading term of the bias integral)
FLOAT32_NORM = 1e-6             # float32: max | ||q|| - 1 |, measured 1.6e-7


def _bench():
    spec = importlib.util.spec_from_file_location("longrun", ROOT / "bench" / "longrun.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


longrun = _bench()


@pytest.fixture(scope="module")
def result():
    return longrun.run(SAMPLES, ("paper", "extended"), chunk_size=CHUNK, seed=0)


def decades_from(rows, first=1000):
    return [r for r in rows if r["first"] >= first]


@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_norm_stays_one_on_every_sample(result, variant):
    assert result["variants"][variant]["norm_dev"] <= longrun.NORM_TARGET


def test_paper_error_is_bounded_and_does_not_grow(result):
    rows = decades_from(result["variants"]["paper"]["decades"])
    assert len(rows) == 4  # 10³, 10⁴, 10⁵ and the last sample (10⁶)
    full = [r for r in rows if r["n"] == 9 * r["first"]]
    assert max(r["max_total"] for r in rows) <= PAPER_MAX_DEG
    assert max(r["rms_total"] for r in full) <= PAPER_RMS_DEG
    assert full[-1]["max_total"] <= PAPER_GROWTH * full[0]["max_total"]


def test_extended_inclination_is_bounded(result):
    rows = decades_from(result["variants"]["extended"]["decades"])
    assert max(r["max_inclination"] for r in rows) <= EXT_INCL_MAX_DEG


def test_extended_heading_is_bounded(result):
    rows = decades_from(result["variants"]["extended"]["decades"])
    assert max(r["max_heading"] for r in rows) <= EXT_HEAD_REQ_DEG


def test_sample_accounting(result):
    for v in ("paper", "extended"):
        rows = result["variants"][v]["decades"]
        assert sum(r["n"] for r in rows) == SAMPLES
        assert [r["first"] for r in rows] == [10**d for d in range(7)]


def test_chunked_processing_equals_one_call():
    """The bench's premise: process() on consecutive chunks continues exactly where it stopped."""
    motion = longrun.Motion(3)
    q_true, gyr, acc, mag, _ = longrun.chunk(motion, 10**7, 20_000, 3, 0)   # far into the run
    for variant in ("paper", "extended"):
        whole = coahrs.Observer(longrun.RATE_HZ, variant=variant).process(gyr, acc, mag)
        obs = coahrs.Observer(longrun.RATE_HZ, variant=variant)
        parts = [obs.process(gyr[i:i + 3001], acc[i:i + 3001], mag[i:i + 3001]) for i in range(0, 20_000, 3001)]
        np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_motion_is_consistent_across_chunk_boundaries():
    """The true rate of a chunk's first sample comes from the previous chunk's last attitude."""
    motion = longrun.Motion(1)
    q_a, g_a, *_ = longrun.chunk(motion, 5_000, 1_000, 1, 0)
    q_b, g_b, *_ = longrun.chunk(motion, 5_500, 500, 1, 1)
    np.testing.assert_array_equal(q_a[500:], q_b)
    assert np.max(np.degrees(np.linalg.norm(g_a, axis=1))) <= longrun.MAX_RATE_DPS + 5.0  # + bias and noise


def test_float32_norm_over_the_long_run():
    res = longrun.run(200_000, ("paper", "extended"), chunk_size=100_000, seed=0, dtype=np.float32)
    for v in ("paper", "extended"):
        assert res["variants"][v]["norm_dev"] <= FLOAT32_NORM
