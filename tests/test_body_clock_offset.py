"""coahrs.body.estimate_clock_offset: a constant offset between two sensors' clocks from their
angular rates, on the chain simulator, and its refusals."""

from pathlib import Path

import numpy as np
import pytest

from coahrs.body import ClockOffsetError, estimate_clock_offset, load_model, simulate_chain

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"


@pytest.fixture(scope="module")
def knee():
    # 60 s of varied movement: the rates do not repeat themselves
    return simulate_chain(load_model(MODELS / "knee.toml"), 60.0, 100.0, movement="varied", seed=2)


@pytest.mark.parametrize("offset_s", [-2.0, -1.237, -0.004, 0.0, 0.731, 1.5, 2.0])
def test_offsets_of_two_seconds_either_way_within_a_sample(knee, offset_s):
    """The shank sensor's clock reads ``offset_s`` more than the thigh's, and it recorded a shorter
    stretch: the offset comes back within one sample period."""
    t = knee.t_s
    inside = (t >= 3.0) & (t < 55.0)
    est = estimate_clock_offset(t, knee.sensors["thigh_imu"].gyr, t[inside] + offset_s,
                                knee.sensors["shank_imu"].gyr[inside], names=("thigh", "shank"))
    assert abs(est.offset_s - offset_s) < 1.0 / knee.rate_hz
    assert est.correlation > 0.8 and est.axes_correlation > est.correlation
    assert est.step_s == pytest.approx(0.01)
    assert est.overlap_s == pytest.approx(52.0, abs=0.05)
    assert not est.runner_up_correlation > 0.9 * est.correlation


def test_the_other_way_round_and_at_another_rate(knee):
    """Swapping the sensors negates the offset; a sensor at half the rate is matched on the finer grid."""
    t = knee.t_s
    inside = (t >= 3.0) & (t < 55.0)
    g1, g2 = knee.sensors["thigh_imu"].gyr, knee.sensors["shank_imu"].gyr
    est = estimate_clock_offset(t[inside] + 1.3, g2[inside], t, g1)
    assert abs(est.offset_s + 1.3) < 0.01
    est = estimate_clock_offset(t, g1, t[inside][::2] - 0.8, g2[inside][::2])
    assert abs(est.offset_s + 0.8) < 0.01


def test_no_movement_is_refused():
    rng = np.random.default_rng(1)
    t = np.arange(3000) / 100.0
    still = 0.001 * rng.standard_normal((3000, 3))
    moving = np.column_stack([np.sin(t), np.cos(0.7 * t), np.sin(0.3 * t)])
    with pytest.raises(ClockOffsetError, match=r"shank hardly turns .* deg/s RMS.*shake them together"):
        estimate_clock_offset(t, moving, t, still, names=("thigh", "shank"))


def test_a_periodic_movement_is_ambiguous():
    """A pendulum swinging at one frequency matches itself one period later: refused, naming both offsets."""
    rec = simulate_chain(load_model(MODELS / "knee.toml"), 30.0, 100.0, movement="pendulum", seed=1)
    t = rec.t_s
    with pytest.raises(ClockOffsetError, match=r"ambiguous: [+-]\d+\.\d+ s and [+-]\d+\.\d+ s match alike"):
        estimate_clock_offset(t, rec.sensors["thigh_imu"].gyr, t + 0.5, rec.sensors["shank_imu"].gyr)


def test_unrelated_movements_give_a_flat_correlation(knee):
    other = simulate_chain(load_model(MODELS / "knee.toml"), 60.0, 100.0, movement="varied", seed=7)
    t = knee.t_s
    with pytest.raises(ClockOffsetError, match=r"do not match at any offset searched \(best correlation 0\.\d\d"):
        estimate_clock_offset(t, knee.sensors["thigh_imu"].gyr, t, other.sensors["thigh_imu"].gyr)


def test_bad_arguments(knee):
    t, g = knee.t_s, knee.sensors["thigh_imu"].gyr
    with pytest.raises(ValueError, match="min_overlap"):
        estimate_clock_offset(t, g, t, g, min_overlap=0.0)
    with pytest.raises(ValueError, match="max_offset_s"):
        estimate_clock_offset(t, g, t, g, max_offset_s=-1.0)
    with pytest.raises(ValueError, match=r"second sensor: time stamps \(N,\) and gyr \(N, 3\)"):
        estimate_clock_offset(t, g, t[:10], g)
    with pytest.raises(ClockOffsetError, match="fewer than 3 valid samples"):
        estimate_clock_offset(t, g, t, np.full_like(g, np.nan))
    # within max_offset_s of lining up the starts only: an offset beyond is not found
    inside = (t >= 3.0) & (t < 55.0)
    with pytest.raises(ClockOffsetError):
        estimate_clock_offset(t, g, t[inside] + 1.9, knee.sensors["shank_imu"].gyr[inside], max_offset_s=0.5,
                              min_correlation=0.8)
