"""The extended variant: the C core (update_extended) against its NumPy twin, and its saved state.

The twin is ``coahrs.reference.ExtendedReferenceObserver``; both take the same dict of C parameter
names (``coahrs._core.default_params("extended")``). The twin runs a Python loop (about a
millisecond a sample), so the recordings are short: 10 s at 40 Hz, and a 30-s slice of one BROAD
trial.
"""

from pathlib import Path

import numpy as np
import pytest

from coahrs import _core, reference, sim
from coahrs.quaternion import quat_conj, quat_normalize, quat_rotate, quat_to_matrix

BROAD = Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
BROAD_TRIAL = BROAD / "30_disturbed_stationary_magnet_C.hdf5"

#: Quaternions (and the gyro bias, rad/s) of the core and the twin agree to this.
TOL = 1e-9
RATE_HZ = 40.0
DURATION_S = 10.0

FLAG = {name: getattr(_core, "FLAG_" + name) for name in (
    "INITIALISED", "NO_ACC", "NO_MAG", "BAD_GYR", "BAD_DT", "SATURATED", "UNINITIALISED",
    "REST", "ACC_DISTURBED", "MAG_DISTURBED", "MAG_NEW_FIELD", "BIAS_CONVERGED")}


def c_params(frame, **overrides):
    """The extended defaults with C field names, for both the core and the twin."""
    p = _core.default_params("extended")
    p["frame"] = _core.FRAME_NED if frame == "NED" else _core.FRAME_ENU
    p.update(overrides)
    return p


def run_core(params, gyr, acc, mag, dt, quat0=None):
    obs = _core.Observer(params)
    obs.reset(quat0)
    quat, flags, bias = obs.update_batch(gyr, acc, mag, dt)
    return quat, flags, bias, obs


def run_twin(params, gyr, acc, mag, dt, quat0=None):
    obs = reference.ExtendedReferenceObserver(params, quat0)
    quat, flags, bias = reference.estimate_extended(gyr, acc, mag, dt=dt, observer=obs)
    return quat, flags, bias, obs


def assert_agree(core, twin, *, exact_bias=False):
    q_c, f_c, b_c = core[:3]
    q_t, f_t, b_t = twin[:3]
    np.testing.assert_array_equal(f_t, f_c)
    assert np.abs(q_c - q_t).max() < TOL
    if exact_bias:
        np.testing.assert_array_equal(b_t, b_c)
    else:
        assert np.abs(b_c - b_t).max() < TOL


def count(flags, name):
    return int(np.count_nonzero(flags & FLAG[name]))


# ---------------------------------------------------------------------------------------------
# simulated recordings


def rest_recording(frame, seed):
    """Robot moves with pauses long enough for the rest detector (1.5 s), MTi noise and 1 °/s bias."""
    return sim.make_recording("robot", duration_s=DURATION_S, rate_hz=RATE_HZ, frame=frame, seed=seed,
                              pause_s=(2.5, 4.0))


def accel_recording(frame, seed):
    """Fast rotation (up to 200 °/s) with a translation of up to ≈ 9 m/s² of linear acceleration."""
    return sim.make_recording("random", duration_s=DURATION_S, rate_hz=RATE_HZ, frame=frame, seed=seed,
                              max_rate_dps=200.0, translation_m=0.15, translation_freq_hz=(0.5, 1.2))


def human_recording(frame, seed):
    return sim.make_recording("human", duration_s=DURATION_S, rate_hz=RATE_HZ, frame=frame, seed=seed)


def mag_disturbed_recording(frame, seed):
    """The rest recording with an earth-fixed field added from 3 s to 8 s: +30 % of the field along
    it and 30 % of its norm towards east (norm and heading both off, consistent with itself)."""
    rec = rest_recording(frame, seed)
    east = np.array([0.0, 1.0, 0.0]) if frame == "NED" else np.array([1.0, 0.0, 0.0])
    d_n = 0.3 * rec.mag_ref + 0.3 * rec.field_norm * east
    sl = (rec.t_s > 3.0) & (rec.t_s < 8.0)
    rec.mag = rec.mag.copy()
    rec.mag[sl] += quat_rotate(quat_conj(rec.quat[sl]), d_n)
    return rec


def bad_samples_recording(frame, seed):
    """Human motion with unusable samples: non-finite and overflowing rates, zero and non-finite
    accelerometer, zero and accelerometer-parallel magnetometer; the dt are spoilt by the caller."""
    rec = human_recording(frame, seed)
    rec.gyr, rec.acc, rec.mag = rec.gyr.copy(), rec.acc.copy(), rec.mag.copy()
    rec.acc[0] = 0.0                      # no attitude from the first sample: UNINITIALISED
    rec.gyr[50] = np.nan
    rec.gyr[51] = [1e300, 0.0, 0.0]       # finite, but ω·dt overflows the rotation angle
    rec.acc[100] = 0.0
    rec.acc[101] = [np.inf, 0.0, 0.0]
    rec.mag[150] = 0.0
    rec.mag[151] = 2.0 * rec.acc[151]     # parallel to the accelerometer
    rec.mag[152] = np.nan
    return rec


def outage_recording(frame, seed):
    """Human motion with accelerometer and magnetometer outages (NaN rows) long enough for the
    interval cap of sensor_interval to bind, and a stretch where the magnetometer has every third
    row only (a slower sensor: its intervals are not shortened)."""
    rec = human_recording(frame, seed)
    rec.acc, rec.mag = rec.acc.copy(), rec.mag.copy()
    rec.acc[100:180] = np.nan
    rec.mag[200:280] = np.nan
    every_third = rec.mag[300:380:3].copy()
    rec.mag[300:380] = np.nan
    rec.mag[300:380:3] = every_third
    return rec


def hard_iron_recording(frame, seed):
    """Fast rotation with a sensor-fixed offset of 60 % of the field from 4 s on (a magnet attached):
    the online hard-iron fit restarts when the samples leave the first sphere and adopts the new
    offset once the rotation has spread them over the second."""
    rec = sim.make_recording("random", duration_s=DURATION_S, rate_hz=RATE_HZ, frame=frame, seed=seed,
                             max_rate_dps=300.0)
    d = np.random.default_rng([seed, 9]).standard_normal(3)
    return sim.add_mag_disturbance(rec, 0.6 * rec.field_norm * d / np.linalg.norm(d), 4.0, DURATION_S, axes="sensor")


def consumer_gyro_recording(frame, seed):
    """A consumer MEMS gyro: a bias of 4 °/s (above rest_gyr_th), 3 s still, then rotation. With the
    wide prior the rest is found against the bias's margin, the bias is the running mean there, the
    rest shrinks the filter's variance and the estimate is converged from then on."""
    d = np.random.default_rng([seed, 4]).standard_normal(3)
    traj = sim.with_rest(sim.random_rotation(DURATION_S - 3.0, RATE_HZ, frame=frame, seed=seed), before_s=3.0)
    return sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=tuple(np.radians(4.0) * d / np.linalg.norm(d))))


def consumer_in_motion_recording(frame, seed):
    """The same gyro in continuous rotation with the default prior: the wide prior's filter departs
    from the narrow one's by more than σ₀ within seconds, and the filter takes it over."""
    d = np.random.default_rng([seed, 5]).standard_normal(3)
    traj = sim.random_rotation(DURATION_S, RATE_HZ, frame=frame, seed=seed)
    return sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=tuple(np.radians(4.0) * d / np.linalg.norm(d))))


def random_rotation_matrix(rng):
    return quat_to_matrix(quat_normalize(rng.normal(size=4)))


def variable_dt(n, rng):
    """Time steps jittered ±50 % around 1/RATE_HZ."""
    return rng.uniform(0.5, 1.5, n) / RATE_HZ


#: name: (recording, parameter overrides (C names), flags the case must exercise).
CASES = {
    "defaults": (rest_recording, {}, ["REST"]),
    "raw_acc_with_rejection": (accel_recording, {"acc_filter_tau": 0.0, "acc_rejection": True,
                                                 "acc_rejection_gyr": 2.0}, ["ACC_DISTURBED"]),
    "no_bias_at_rest": (rest_recording, {"bias_at_rest": False}, ["REST"]),
    "no_bias_in_motion": (rest_recording, {"bias_in_motion": False}, ["REST"]),
    "no_bias": (rest_recording, {"bias_at_rest": False, "bias_in_motion": False, "rest_min_time": 0.5}, ["REST"]),
    "fixed_inclination_mount_lma": (human_recording, {
        "mag_inclination_from_data": False, "mag_inclination": np.radians(55.0), "lma_iterations": 2,
        "lma_lambda": 0.1, "lma_alpha": 0.7, "k_sat": [0.02, 0.03, 0.01], "k_lin": [0.5, 0.8, 0.3],
        "boundary_layer": 0.05, "acc_filter_tau": 0.5, "bias_gain": 0.05}, []),
    "initial_quat": (accel_recording, {"acc_filter_tau": 1.0}, []),
    "bad_samples": (bad_samples_recording, {}, ["UNINITIALISED", "BAD_GYR", "NO_ACC", "BAD_DT"]),
    "outages": (outage_recording, {}, ["NO_ACC"]),
    "consumer_gyro": (consumer_gyro_recording, {"bias_sigma_init": np.radians(2.5)}, ["REST", "BIAS_CONVERGED"]),
    "consumer_in_motion": (consumer_in_motion_recording, {}, []),
    # Magnetometer switches (cases that run with a magnetometer only):
    "mag_disturbance": (mag_disturbed_recording, {}, ["MAG_DISTURBED"]),
    "mag_no_rejection": (mag_disturbed_recording, {"mag_rejection": False}, []),
    "mag_disturbed_gain": (mag_disturbed_recording, {"mag_disturbed_gain": 0.2, "mag_new_field_time": 0.0},
                           ["MAG_DISTURBED"]),
    "mag_new_field": (mag_disturbed_recording, {"mag_new_field_time": 1.0, "mag_recover_time": 0.5},
                      ["MAG_DISTURBED", "MAG_NEW_FIELD"]),
    "mag_hard_iron": (hard_iron_recording, {"mag_hard_iron_tracking": True, "mag_hard_iron_tau": 2.0,
                                            "mag_hard_iron_min_spread": 0.01, "mag_hard_iron_max_error": 0.2}, []),
}
MAG_ONLY = {"mag_disturbance", "mag_no_rejection", "mag_disturbed_gain", "mag_new_field", "mag_hard_iron"}
PARAMS = [(case, frame, with_mag) for case in CASES for frame in ("NED", "ENU") for with_mag in (True, False)
          if with_mag or case not in MAG_ONLY]


@pytest.mark.parametrize("case,frame,with_mag", PARAMS)
def test_c_core_matches_twin_extended(case, frame, with_mag):
    make, overrides, must_flag = CASES[case]
    seed = sorted(CASES).index(case)
    rng = np.random.default_rng([seed, int(frame == "ENU"), int(with_mag)])
    rec = make(frame, seed)
    n = len(rec.gyr)
    params = c_params(frame, **overrides)
    if case == "fixed_inclination_mount_lma":
        for key in ("mount_gyr", "mount_acc", "mount_mag"):
            params[key] = random_rotation_matrix(rng).ravel()
    # "defaults": a constant 1/32 s, whose sums are exact, so that the rest timer meets
    # rest_min_time (48/32 s) exactly, testing the ">=" of at_rest; the other cases: jittered dt.
    dt = np.full(n, 2.0**-5) if case == "defaults" else variable_dt(n, rng)
    if case == "bad_samples":
        dt[200], dt[201], dt[202] = 0.0, -0.01, np.nan
    quat0 = quat_normalize(rng.normal(size=4)) if case == "initial_quat" else None
    mag = rec.mag if with_mag else None

    core = run_core(params, rec.gyr, rec.acc, mag, dt, quat0)
    twin = run_twin(params, rec.gyr, rec.acc, mag, dt, quat0)
    for name in must_flag:
        assert count(core[1], name) > 0, f"{case}: no sample flagged {name}, the case does not test it"
    # The bias is learned at rest only (from the rest filter, identical operations): bit for bit.
    assert_agree(core, twin, exact_bias=not params["bias_in_motion"])
    if not params["bias_at_rest"] and not params["bias_in_motion"]:
        assert not np.any(core[2]) and not np.any(twin[2])
    # Every state field, at the end.
    s_c, s_t = core[3].get_state(), twin[3].get_state()
    if params["mag_hard_iron_tracking"]:
        assert np.linalg.norm(s_c["mag_hard_iron"]) > 0.1 * rec.field_norm, f"{case}: no offset adopted"
    if case == "consumer_in_motion":
        assert s_c["bias_wide"][0] == 0.0, f"{case}: the wide prior's filter was not taken over"
    if case == "defaults":
        assert s_c["bias_wide"][0] == 0.0 and s_c["bias_rested"][0] == 1.0  # a rest ends the wide filter
    assert s_c.keys() == s_t.keys()
    for key, v in s_c.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_allclose(s_t[key], v, rtol=1e-9, atol=TOL, err_msg=key)
        else:
            assert s_t[key] == v, key


def test_twin_takes_the_core_default_dict_and_state_layout():
    params = _core.default_params("extended")
    twin = reference.ExtendedReferenceObserver(params)
    core = _core.Observer(params)
    s_c, s_t = core.get_state(), twin.get_state()
    assert list(s_t) == list(s_c)
    for key, v in s_c.items():
        np.testing.assert_array_equal(s_t[key], v, err_msg=key)
    with pytest.raises(ValueError, match="unknown"):
        reference.ExtendedReferenceObserver({**params, "no_such_field": 1.0})
    with pytest.raises(ValueError, match="variant"):
        reference.ExtendedReferenceObserver(_core.default_params("paper"))


# ---------------------------------------------------------------------------------------------
# saved state


@pytest.fixture(scope="module")
def disturbed():
    """A recording with rests and a magnetic disturbance, parameters that accept a new field."""
    rec = mag_disturbed_recording("NED", 3)
    dt = variable_dt(len(rec.gyr), np.random.default_rng(3))
    params = c_params("NED", mag_new_field_time=1.0, mag_recover_time=0.5, mag_disturbed_gain=0.1,
                      acc_rejection=True)
    full = run_core(params, rec.gyr, rec.acc, rec.mag, dt)
    assert count(full[1], "REST") and count(full[1], "MAG_NEW_FIELD")
    return rec, dt, params, full


#: Split points: moving, at rest, inside the magnetic disturbance, while it is being accepted.
SPLITS = (1, 37, 100, 150, 200, 250, 330)


@pytest.mark.parametrize("k", SPLITS)
def test_core_state_restored_into_a_fresh_observer_resumes_bit_for_bit(disturbed, k):
    rec, dt, params, (q_full, f_full, b_full, _) = disturbed
    first = _core.Observer(params)
    first.update_batch(rec.gyr[:k], rec.acc[:k], rec.mag[:k], dt[:k])
    saved = first.get_state()
    fresh = _core.Observer(params)
    fresh.set_state(saved)
    q, f, b = fresh.update_batch(rec.gyr[k:], rec.acc[k:], rec.mag[k:], dt[k:])
    np.testing.assert_array_equal(q, q_full[k:])
    np.testing.assert_array_equal(f, f_full[k:])
    np.testing.assert_array_equal(b, b_full[k:])


@pytest.mark.parametrize("k", SPLITS[::2])
def test_twin_continues_from_the_core_state(disturbed, k):
    rec, dt, params, (q_full, f_full, b_full, _) = disturbed
    first = _core.Observer(params)
    first.update_batch(rec.gyr[:k], rec.acc[:k], rec.mag[:k], dt[:k])
    twin = reference.ExtendedReferenceObserver(params)
    twin.set_state(first.get_state())
    np.testing.assert_array_equal(twin.quat, first.quat)
    q, f, b = reference.estimate_extended(rec.gyr[k:], rec.acc[k:], rec.mag[k:], dt=dt[k:], observer=twin)
    np.testing.assert_array_equal(f, f_full[k:])
    assert np.abs(q - q_full[k:]).max() < TOL
    assert np.abs(b - b_full[k:]).max() < TOL


def test_core_continues_from_the_twin_state(disturbed):
    rec, dt, params, (q_full, f_full, _b, _) = disturbed
    k = 150
    twin = reference.ExtendedReferenceObserver(params)
    reference.estimate_extended(rec.gyr[:k], rec.acc[:k], rec.mag[:k], dt=dt[:k], observer=twin)
    core = _core.Observer(params)
    core.set_state(twin.get_state())
    q, f, _ = core.update_batch(rec.gyr[k:], rec.acc[k:], rec.mag[k:], dt[k:])
    np.testing.assert_array_equal(f, f_full[k:])
    assert np.abs(q - q_full[k:]).max() < TOL


def test_user_facing_observer_state_and_pickle_resume_bit_for_bit(disturbed):
    import pickle

    import coahrs

    rec, _dt, _params, _full = disturbed
    user = {"mag_new_field_time_s": 1.0, "mag_recover_time_s": 0.5, "mag_disturbed_gain": 0.1, "acc_rejection": True}
    full = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=RATE_HZ, variant="extended", **user)
    k = 200
    obs = coahrs.Observer(RATE_HZ, variant="extended", **user)
    head = obs.process(rec.gyr[:k], rec.acc[:k], rec.mag[:k])
    fresh = coahrs.Observer(RATE_HZ, variant="extended", **user)
    fresh.state = obs.state
    tail = fresh.process(rec.gyr[k:], rec.acc[k:], rec.mag[k:])
    np.testing.assert_array_equal(np.vstack([head, tail]), full)
    again = pickle.loads(pickle.dumps(obs)).process(rec.gyr[k:], rec.acc[k:], rec.mag[k:])
    np.testing.assert_array_equal(again, tail)


# ---------------------------------------------------------------------------------------------
# recorded data


@pytest.mark.skipif(not BROAD_TRIAL.is_file(),
                    reason=f"BROAD trial {BROAD_TRIAL.name} not found in {BROAD} (not shipped with a clone)")
def test_c_core_matches_twin_extended_on_a_broad_trial():
    """30 s of BROAD trial 30 (from 20 s: rest, then motion near a magnet), ENU, the defaults."""
    from coahrs.io import read_broad

    rec = read_broad(BROAD_TRIAL)
    sl = slice(int(20.0 * rec.rate_hz), int(50.0 * rec.rate_hz))
    gyr, acc, mag = (np.ascontiguousarray(x[sl], dtype=float) for x in (rec.gyr, rec.acc, rec.mag))
    dt = np.full(len(gyr), 1.0 / rec.rate_hz)
    # With the default boundary layer (3e-5) the switching term is nearly a sign function: a
    # last-bit difference of the LMA solve (NumPy's solve against the C closed form) can flip it
    # on one sample, and the two then differ by up to the chattering amplitude k_sat·dt. So the
    # strict comparison uses a smooth boundary layer, and the defaults are held to that amplitude.
    params = c_params("ENU", boundary_layer=1e-3)
    core = run_core(params, gyr, acc, mag, dt)
    twin = run_twin(params, gyr, acc, mag, dt)
    assert count(core[1], "REST") and count(core[1], "MAG_DISTURBED")
    assert_agree(core, twin)
    params = c_params("ENU")
    core = run_core(params, gyr, acc, mag, dt)
    twin = run_twin(params, gyr, acc, mag, dt)
    np.testing.assert_array_equal(core[1], twin[1])
    chatter = 2.0 * max(params["k_sat"]) * dt[0] * 10
    assert np.abs(core[0] - twin[0]).max() < chatter


# ---------------------------------------------------------------------------------------------
# warm-up after a start in motion


@pytest.fixture(scope="module")
def shank_in_motion():
    """The first 8 s of the knee chain's shank sensor, started in motion (varied movement, seed 0,
    100 Hz, ENU), so that the warm-up (the first acc_filter_tau) is in it."""
    from coahrs.body import load_model, simulate_chain

    model = Path(__file__).resolve().parents[1] / "examples" / "models" / "knee.toml"
    rec = simulate_chain(load_model(str(model)), 8.0, 100.0, movement="varied", seed=0)
    gyr, acc, mag = (np.ascontiguousarray(x, dtype=float) for x in rec.inputs("shank_imu"))
    return gyr, acc, mag, np.full(len(gyr), 0.01), c_params("ENU")


def test_c_core_matches_twin_during_the_warm_up(shank_in_motion):
    gyr, acc, mag, dt, params = shank_in_motion
    core = run_core(params, gyr, acc, mag, dt)
    twin = run_twin(params, gyr, acc, mag, dt)
    assert_agree(core, twin)
    s_c, s_t = core[3].get_state(), twin[3].get_state()
    for key in ("acc_warm_time", "acc_warm_n", "acc_warm_mean", "mag_warm_field", "mag_dip_ref"):
        np.testing.assert_allclose(s_t[key], s_c[key], rtol=1e-9, atol=TOL, err_msg=key)
    # The mean holds every sample whose clock (the start's step included) is below tau: t = 0.01 ... 3.15 s.
    assert s_c["acc_warm_n"][0] == np.floor(params["acc_filter_tau"] / 0.01)


@pytest.mark.parametrize("k", (1, 50, 200, 400))
def test_state_saved_during_the_warm_up_resumes_bit_for_bit(shank_in_motion, k):
    gyr, acc, mag, dt, params = shank_in_motion
    q_full, f_full, b_full, _ = run_core(params, gyr, acc, mag, dt)
    first = _core.Observer(params)
    first.update_batch(gyr[:k], acc[:k], mag[:k], dt[:k])
    saved = first.get_state()
    assert (saved["acc_warm_time"][0] < params["acc_filter_tau"]) == (k * 0.01 < params["acc_filter_tau"])
    fresh = _core.Observer(params)
    fresh.set_state(saved)
    q, f, b = fresh.update_batch(gyr[k:], acc[k:], mag[k:], dt[k:])
    np.testing.assert_array_equal(q, q_full[k:])
    np.testing.assert_array_equal(b, b_full[k:])
    twin = reference.ExtendedReferenceObserver(params)
    twin.set_state(saved)
    q_t, f_t, b_t = reference.estimate_extended(gyr[k:], acc[k:], mag[k:], dt=dt[k:], observer=twin)
    np.testing.assert_array_equal(f_t, f_full[k:])
    assert np.abs(q_t - q_full[k:]).max() < TOL


def test_streaming_in_chunks_through_the_warm_up_equals_batch(shank_in_motion):
    import coahrs

    gyr, acc, mag, _dt, _params = shank_in_motion
    full = coahrs.estimate(gyr, acc, mag, rate_hz=100.0, frame="ENU")
    obs = coahrs.Observer(100.0, frame="ENU")
    parts = [obs.process(gyr[a:b], acc[a:b], mag[a:b]) for a, b in ((0, 1), (1, 57), (57, 316), (316, 800))]
    np.testing.assert_array_equal(np.vstack(parts), full[:800])
