"""The LMA step (Section II-C) alone: convergence from anywhere, and the C core against its twin."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples

from coahrs import _core
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul, quat_normalize, quat_rotate
from coahrs.reference import attitude_from_vectors, lma_step, reference_vectors

SETTINGS = dict(lma_lambda=0.01, lma_alpha=1.0, mag_weight=1.0)


def random_quat(rng):
    return quat_normalize(rng.normal(size=4))


def far_start(rng, q_true, max_deg=179.0):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.radians(rng.uniform(0.0, max_deg))
    return quat_mul(quat_from_rotvec(axis * angle), q_true)


def measurements(q, frame, incl_deg, rng=None, noise=0.0):
    g, m = reference_vectors(frame, np.radians(incl_deg))
    acc = quat_rotate(quat_conj(q), g) * 9.81
    mag = quat_rotate(quat_conj(q), m) * 48.0
    if rng is not None and noise:
        acc = acc + rng.normal(scale=noise * 9.81, size=3)
        mag = mag + rng.normal(scale=noise * 48.0, size=3)
    return acc, mag, g, m


def angle_deg(a, b):
    return np.degrees(quat_angle(quat_mul(a, quat_conj(b))))


@examples(60)
@given(seed=st.integers(0, 2**32 - 1), frame=st.sampled_from(["NED", "ENU"]),
       incl=st.floats(-80.0, 80.0), weight=st.floats(0.2, 2.0))
def test_repeated_steps_converge_noise_free(seed, frame, incl, weight):
    rng = np.random.default_rng(seed)
    q_true = random_quat(rng)
    acc, mag, g, m = measurements(q_true, frame, incl)
    q = far_start(rng, q_true)
    for _ in range(60):
        q = lma_step(q, acc, mag, g, m, lma_lambda=0.01, lma_alpha=1.0, mag_weight=weight)
    assert angle_deg(q, q_true) < 0.1


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_repeated_steps_converge_noisy(frame):
    """With noise there is no exact solution: from any two starts the steps reach the same fixed
    point (the weighted least-squares attitude), which lies within the noise's reach of the truth."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(40):  # 40 random attitudes per frame (100 took 10 s of the suite's budget each)
        q_true = random_quat(rng)
        acc, mag, g, m = measurements(q_true, frame, 65.0, rng, noise=0.005)
        ends = []
        for _start in range(2):
            q = far_start(rng, q_true)
            for _ in range(60):
                q = lma_step(q, acc, mag, g, m, **SETTINGS)
            ends.append(q)
        assert angle_deg(ends[0], ends[1]) < 1e-6
        worst = max(worst, angle_deg(ends[0], q_true))
    # 0.5 % noise per axis tilts each measured direction by about 0.5°; the heading, set by the
    # field's horizontal part (cos 65° ≈ 0.42 of it), moves by a few times that at worst.
    assert worst < 4.0


def test_right_product_of_step7_fails_for_large_angles():
    """Why step 7 is a left product: applying the earth-frame q_er in body axes does not converge."""
    rng = np.random.default_rng(3)
    failures = 0
    for _ in range(50):
        q_true = random_quat(rng)
        acc, mag, g, m = measurements(q_true, "NED", 60.0)
        q = far_start(rng, q_true)
        for _ in range(60):
            q_m = lma_step(q, acc, mag, g, m, **SETTINGS)
            e_earth = quat_mul(q_m, quat_conj(q))          # the [1, q_er] that was applied on the left
            q = quat_normalize(quat_mul(q, e_earth))       # ... applied on the right instead
        failures += angle_deg(q, q_true) > 1.0
    assert failures > 10


def test_gravity_only_step_keeps_heading():
    rng = np.random.default_rng(5)
    for frame in ("NED", "ENU"):
        g, _ = reference_vectors(frame, 1.0)
        for _ in range(100):
            q = random_quat(rng)
            acc = rng.normal(size=3)
            q_m = lma_step(q, acc, None, g, None, **SETTINGS)
            # The correction q_m ⊗ q̄ is an earth-frame rotation about an axis perpendicular to g.
            e = quat_mul(q_m, quat_conj(q))
            assert abs(e[1:] @ g) < 1e-12


@examples(200)
@given(seed=st.integers(0, 2**32 - 1), frame=st.sampled_from(["NED", "ENU"]),
       with_mag=st.booleans(), lam=st.floats(1e-3, 1.0), alpha=st.floats(0.05, 1.0), weight=st.floats(0.0, 3.0))
def test_c_lma_step_matches_twin(seed, frame, with_mag, lam, alpha, weight):
    rng = np.random.default_rng(seed)
    q = random_quat(rng)
    acc = rng.normal(size=3) * 9.81
    mag = rng.normal(size=3) * 40.0 if with_mag else None
    g, m = reference_vectors(frame, rng.uniform(-1.4, 1.4))
    want = lma_step(q, acc, mag, g, m, lma_lambda=lam, lma_alpha=alpha, mag_weight=weight)
    got = _core.lma_step(q, acc, mag, g, m, lam, alpha, weight)
    np.testing.assert_allclose(got, want, atol=1e-12)


@examples(200)
@given(seed=st.integers(0, 2**32 - 1), frame=st.sampled_from(["NED", "ENU"]), with_mag=st.booleans())
def test_attitude_from_vectors_exact_and_matches_twin(seed, frame, with_mag):
    rng = np.random.default_rng(seed)
    q_true = random_quat(rng)
    acc, mag, g, m = measurements(q_true, frame, rng.uniform(-75, 75))
    want = attitude_from_vectors(acc, mag if with_mag else None, g, m)
    got = _core.attitude_from_vectors(acc, mag if with_mag else None, g, m)
    assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-10
    # With the magnetometer the closed form is the true attitude; without, gravity is matched exactly.
    if with_mag:
        assert angle_deg(got, q_true) < 1e-6
    np.testing.assert_allclose(quat_rotate(got, acc / 9.81), g, atol=1e-10)


def test_attitude_from_vectors_rejects_degenerate_input():
    g, m = reference_vectors("NED", 1.0)
    with pytest.raises(ValueError):
        _core.attitude_from_vectors(np.zeros(3), None, g, m)
    with pytest.raises(ValueError):
        _core.attitude_from_vectors(np.array([0.0, 0.0, -9.81]), np.array([0.0, 0.0, -3.0]), g, m)
