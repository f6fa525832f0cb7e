"""The single-precision core from Python: coahrs._core_f and ``dtype=numpy.float32``.

``_core_f`` is the same binding source built on the core with COAHRS_USE_FLOAT (top-level
CMakeLists.txt). Tolerances against float64, measured on these simulated recordings (60 s at
100 Hz, 12 of them: robot, human, random, static, seeds 0-2; 2026-12): the attitude difference
(the angle of q64* ⊗ q32) stays below 0.001° in paper mode, and below 0.018° (mean 0.006°) in the
extended and offline variants, whose large inclination gain and bias integral let the two
roundings drift apart a little. Their rest detector decides alike in both precisions (its timer
completes rest_min_time to half a step: before that, float flagged a rest a sample later than
double, and a rest that ended on that sample was one precision's only, its bias learned from
the quiet stretch in one and not the other: 0.62° apart for 1.5 s in the offline variant). The
bounds below leave about a factor of three.
"""

import pickle

import numpy as np
import pytest

import coahrs
from coahrs import _core, sim
from coahrs.quaternion import quat_conj, quat_mul

RATE = 100.0
#: (max, mean) attitude difference float32 vs float64 (deg) allowed per variant.
TOL_DEG = {"paper": (0.003, 0.0015), "extended": (0.05, 0.015), "offline": (0.05, 0.015)}


def angle_deg(q1, q2):
    """Angle of q1* ⊗ q2 (deg), robust near zero (no arccos of a dot product close to 1)."""
    e = quat_mul(quat_conj(np.asarray(q1, float)), np.asarray(q2, float))
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(e[:, 1:], axis=1), np.abs(e[:, 0])))


@pytest.fixture(scope="module")
def recordings():
    return [sim.make_recording(kind, 60.0, RATE, seed=seed) for kind, seed in
            (("robot", 1), ("human", 2), ("random", 0), ("static", 2))]


def test_the_float_module_is_built_and_says_its_type():
    from coahrs import _core_f

    assert _core_f.REAL_DTYPE == "float32" and _core.REAL_DTYPE == "float64"
    assert _core_f.REAL_EPS == pytest.approx(np.finfo(np.float32).eps)
    assert set(_core_f.PARAM_NAMES) == set(_core.PARAM_NAMES)
    # Parameters come back as float64 holding the float values.
    p = _core_f.default_params("paper")
    assert p["boundary_layer"] == float(np.float32(0.0005))


@pytest.mark.parametrize("variant", ["paper", "extended", "offline"])
def test_float32_is_close_to_float64_on_simulated_data(recordings, variant):
    worst_max, worst_mean = TOL_DEG[variant]
    for r in recordings:
        q64 = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant=variant)
        q32 = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant=variant, dtype=np.float32)
        assert q32.dtype == np.float32 and q32.shape == q64.shape
        np.testing.assert_allclose(np.linalg.norm(q32.astype(float), axis=1), 1.0, atol=1e-6)
        d = angle_deg(q64, q32)
        assert d.max() < worst_max and d.mean() < worst_mean, (variant, d.max(), d.mean())
        # Not less accurate against the truth.
        e64, e32 = angle_deg(r.quat, q64).mean(), angle_deg(r.quat, q32).mean()
        assert e32 < e64 + 0.05


def test_output_dtypes_are_documented_ones(recordings):
    r = recordings[0]
    est = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="extended", dtype="float32", full_output=True)
    assert est.quat.dtype == np.float32 and est.gyr_bias.dtype == np.float32 and est.flags.dtype == np.uint32
    q, f = coahrs.estimate(r.gyr, r.acc, None, rate_hz=RATE, dtype=np.dtype("float32"), return_flags=True, variant="paper")
    assert q.dtype == np.float32 and f.dtype == np.uint32
    # Inputs of any dtype are rounded to float32 first: float32 input gives the same result.
    q_in32 = coahrs.estimate(r.gyr.astype(np.float32), r.acc.astype(np.float32), None, rate_hz=RATE, dtype=np.float32, variant="paper")
    np.testing.assert_array_equal(q, q_in32)
    # The default stays float64.
    assert coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="paper").dtype == np.float64


@pytest.mark.parametrize("bad", [np.float16, "double64", None, int, np.complex64, "f2", "float128"])
def test_dtype_is_checked(recordings, bad):
    r = recordings[0]
    with pytest.raises(ValueError, match="dtype"):
        coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, dtype=bad, variant="paper")
    with pytest.raises(ValueError, match="dtype"):
        coahrs.Observer(RATE, dtype=bad, variant="paper")


@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_float32_streaming_equals_batch_and_state_resumes_exactly(recordings, variant):
    r = recordings[1]
    n = 1500
    batch = coahrs.Observer(RATE, variant=variant, dtype=np.float32).process(r.gyr[:n], r.acc[:n], r.mag[:n])
    obs = coahrs.Observer(RATE, variant=variant, dtype=np.float32)
    assert obs.dtype == np.float32
    stream = []
    for i in range(n // 2):
        stream.append(obs.update(r.gyr[i], r.acc[i], r.mag[i]))
    saved = obs.state
    resumed = coahrs.Observer(RATE, variant=variant, dtype=np.float32)
    resumed.state = saved
    clone = pickle.loads(pickle.dumps(obs))
    assert clone.dtype == np.float32
    for i in range(n // 2, n):
        stream.append(resumed.update(r.gyr[i], r.acc[i], r.mag[i]))
        clone.update(r.gyr[i], r.acc[i], r.mag[i])
    stream = np.array(stream)
    assert stream.dtype == np.float64  # update returns float64 holding the float32 values
    np.testing.assert_array_equal(stream, batch.astype(np.float64))
    np.testing.assert_array_equal(clone.quat, resumed.quat)


def test_float32_core_differs_from_float64_core(recordings):
    # The float module really runs in single precision (not a float64 result cast at the end).
    r = recordings[2]
    q64 = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="paper")
    q32 = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="paper", dtype=np.float32)
    assert not np.array_equal(q64.astype(np.float32), q32)
