"""The accelerometer filter's time constant follows the data (``acc_filter_tau_clean_s``,
``acc_clean_tol``; core/src/acc_filter.c ``coahrs_acc_filter_adapt``): short where the specific
force stays within the tolerance of the filtered gravity (rotation alone), ``acc_filter_tau_s``
where an acceleration moves it away, in direction as well as in norm.

The simulator's rotations carry no acceleration of the sensor, its translations are added with
``sim.add_linear_acceleration``; every figure is against the same run with a fixed time constant
(``acc_filter_tau_clean_s=0``). The C core's own checks are in core/tests/test_acc_filter.c; the
twin follows the core on every case of tests/test_reference_extended.py.
"""

import numpy as np
import pytest

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors

RATE_HZ = 100.0
FIXED = {"acc_filter_tau_clean_s": 0.0}


def _rms_deg(m, what, after_s, sixd=True, **kw):
    q = coahrs.estimate(m.gyr, m.acc, None if sixd else m.mag, rate_hz=RATE_HZ, frame="ENU", **kw)
    e = getattr(attitude_errors(q, m.quat), what)[int(after_s * RATE_HZ):]
    return float(np.degrees(np.sqrt(np.mean(e ** 2))))


def test_rotation_without_acceleration_is_followed_closer():
    """Random rotation up to 90 °/s with the MTi's noise and 1 °/s bias (6D): the shorter filter
    follows the inclination and the bias filter learns more of the bias (measured: 0.45-0.87 of the
    fixed filter's error on these seeds, 0.76 in the mean)."""
    ratios = []
    for seed in range(6):
        m = sim.simulate(sim.random_rotation(40.0, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=90.0), seed=seed)
        ratios.append(_rms_deg(m, "inclination", 10.0) / _rms_deg(m, "inclination", 10.0, **FIXED))
    assert max(ratios) < 0.95, ratios
    assert np.mean(ratios) < 0.85, ratios


@pytest.mark.parametrize("acc_mps2,duration_s", [(0.3, 1.0), (0.3, 3.0), (1.0, 1.0), (1.0, 3.0)])
def test_horizontal_accelerations_are_filtered_as_with_the_fixed_time_constant(acc_mps2, duration_s):
    """Five horizontal accelerations of random direction on a slow rotation: across gravity they
    change the norm by 0.05 % (0.3 m/s²) to 0.5 % (1 m/s²), too little for a test on the norm, but
    turn the specific force by 1.8-5.8°, beyond the tolerance (1.7°): the filter is as long as the
    fixed one while they last (measured: -7 % to +5 % on these seeds)."""
    ratios = []
    for seed in range(2):
        traj = sim.random_rotation(40.0, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=30.0)
        rng = np.random.default_rng(seed)
        for k in range(5):
            d = rng.normal(size=2)
            traj = sim.add_linear_acceleration(traj, np.r_[acc_mps2 * d / np.linalg.norm(d), 0.0], 8.0 + 6.0 * k,
                                               duration_s)
        m = sim.simulate(traj, seed=seed)
        ratios.append(_rms_deg(m, "inclination", 5.0) / _rms_deg(m, "inclination", 5.0, **FIXED))
    assert max(ratios) < 1.08, ratios


def test_the_time_constant_is_short_in_rotation_and_long_in_an_acceleration():
    """The state says which time constant the filter runs at: after 20 s of rotation alone near
    the short one, at the end of a 2-s acceleration of 1 m/s² across gravity exactly the long one,
    and short again some seconds after it."""
    traj = sim.random_rotation(40.0, RATE_HZ, frame="ENU", seed=3, max_rate_dps=60.0)
    traj = sim.add_linear_acceleration(traj, np.array([1.0, 0.0, 0.0]), 20.0, 2.0)
    m = sim.simulate(traj, seed=3)
    obs = coahrs.Observer(rate_hz=RATE_HZ, frame="ENU")
    tau = obs.state["acc_tau_now"]
    seen = {}
    for k in range(len(m.gyr)):
        obs.update(m.gyr[k], m.acc[k])
        if k + 1 in (int(20.0 * RATE_HZ), int(22.0 * RATE_HZ), int(35.0 * RATE_HZ)):
            seen[k + 1] = float(obs.state["acc_tau_now"][0])
    long_tau = coahrs.Observer(rate_hz=RATE_HZ).params["acc_filter_tau_s"]
    short_tau = coahrs.Observer(rate_hz=RATE_HZ).params["acc_filter_tau_clean_s"]
    before, during, after = (seen[int(t * RATE_HZ)] for t in (20.0, 22.0, 35.0))
    assert tau[0] == 0.0  # no coefficients before the first sample
    assert before < 0.5 * (short_tau + long_tau), seen
    assert during == long_tau, seen
    assert after < 0.5 * (short_tau + long_tau), seen
