"""Convergence from any start (issue 17): an explicit initial attitude is a start, not a
measurement. From errors up to 180° about random axes, 9D, MTi noise and bias: the extended
variant within 5° by 3 s at rest (and staying there) and by 5 s in motion; the paper variant with
its initialisation phase (``init_time_s``) the same; the published paper variant unchanged (its
pin is tests/test_paper_pin.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors
from coahrs.quaternion import quat_from_rotvec, quat_mul
from profiles import examples

RATE = 100.0


def _case(seed, moving, angle_deg, axis):
    traj = (sim.random_rotation(10.0, RATE, frame="ENU", seed=seed, max_rate_dps=90.0) if moving
            else sim.stationary(10.0, RATE, frame="ENU", seed=seed))
    m = sim.simulate(traj, seed=seed)
    axis = np.asarray(axis, dtype=float)
    q0 = quat_mul(m.quat[0], quat_from_rotvec(axis / np.linalg.norm(axis) * np.radians(angle_deg)))
    return m, q0


def _errors_deg(q, m):
    return np.degrees(attitude_errors(q, m.quat).total)


unit3 = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@examples(12)
@given(seed=st.integers(0, 2 ** 16), moving=st.booleans(), angle_deg=st.floats(0.0, 180.0), axis=unit3)
# explored: a bias learned from the start's convergence (-0.35 against +0.95 deg/s), drifting 5 deg off
@example(seed=9965, moving=False, angle_deg=64.0, axis=(-1.0, -1.0, -1.0))
# explored: headings measured through an inclination still far off, kept by the running mean
@example(seed=198, moving=False, angle_deg=123.0, axis=(0.0, 1.0, 1.0))
@example(seed=198, moving=True, angle_deg=123.0, axis=(0.0, 1.0, 1.0))
def test_the_extended_variant_forgets_a_wrong_start(seed, moving, angle_deg, axis):
    m, q0 = _case(seed, moving, angle_deg, axis)
    e = _errors_deg(coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU", initial_quat=q0), m)
    if moving:
        assert np.min(e[: int(5 * RATE)]) < 5.0
    else:
        assert np.all(e[int(3 * RATE):] < 5.0)


@examples(12)
@given(seed=st.integers(0, 2 ** 16), moving=st.booleans(), angle_deg=st.floats(0.0, 170.0), axis=unit3)
def test_the_paper_variant_with_its_initialisation_phase_forgets_a_wrong_start(seed, moving, angle_deg, axis):
    # (not within 10° of half a turn: there the paper's LMA step, whose gradient vanishes for
    # opposite vectors, takes longer: 178° off, still 9.6° off after 3 s; 179.9° about (0, 1, 1): 10 s)
    m, q0 = _case(seed, moving, angle_deg, axis)
    e = _errors_deg(coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU", variant="paper",
                                    initial_quat=q0, init_time_s=3.0), m)
    assert np.min(e[: int((5 if moving else 3) * RATE)]) < 5.0


def test_as_published_the_paper_variant_keeps_a_wrong_start_for_long():
    m, q0 = _case(3, False, 150.0, (0.3, -0.5, 0.8))
    e = _errors_deg(coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU", variant="paper",
                                    initial_quat=q0), m)
    assert np.min(e) > 20.0   # its gains as the paper gives them: init_time_s is off by default


def test_in_6d_an_explicit_heading_is_kept():
    # at rest (in motion the 6D heading drifts with the unlearned vertical bias, whatever the start)
    m, _ = _case(5, False, 0.0, (1.0, 0.0, 0.0))
    q0 = quat_mul(quat_from_rotvec(np.radians([0.0, 0.0, 40.0])), m.quat[0])   # about the vertical: heading only
    q = coahrs.estimate(m.gyr, m.acc, None, rate_hz=RATE, frame="ENU", initial_quat=q0)
    err = attitude_errors(q, m.quat)
    assert np.all(np.abs(np.abs(np.degrees(err.heading)) - 40.0) < 3.0) and np.degrees(err.inclination[-1]) < 3.0


def test_init_time_is_refused_where_it_does_not_belong():
    m, _ = _case(1, False, 0.0, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="init_time_s.*belongs to variant='paper'"):
        coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, init_time_s=3.0)
    with pytest.raises(ValueError, match="init_time_s"):
        coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, variant="paper", init_time_s=-1.0)


# A start from data in motion. The accelerometer filter's warm-up holds the running mean of the
# specific force for its first acc_filter_tau, then runs from it held steady; the bias filter's
# low-passes, which model that filter, start there again (coahrs_bias_filter_restart). Run through
# the warm-up instead, they claimed part of a drift the filter did not show yet, its first
# measurements taught the filter that there was no bias, and the MTi's bias of 1 °/s per axis held
# the estimate near 5° until 10-11 s. Measured on these 15-s recordings: largest error 5.14°
# (5.9° before), largest after 9 s 3.50° (5.75°; over 5° on seeds 2, 8, 10, 12, 13 and 14).
@pytest.mark.parametrize("seed", range(16))
def test_a_start_from_data_in_motion_learns_the_bias_within_seconds(seed):
    m = sim.simulate(sim.random_rotation(15.0, RATE, frame="ENU", seed=seed, max_rate_dps=90.0), seed=seed)
    e = _errors_deg(coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU"), m)
    assert e.max() < 5.5, f"{e.max():.2f} deg at {np.argmax(e) / RATE:.1f} s"
    assert e[int(9 * RATE):].max() < 4.0, f"{e[int(9 * RATE):].max():.2f} deg after 9 s"
