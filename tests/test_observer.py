"""The complementary observer: C core against its NumPy twin, and behaviour on simulated truth."""

import itertools
import pickle

import numpy as np
import pytest

import coahrs
from coahrs import reference, sim
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul, quat_normalize

# ---------------------------------------------------------------------------------------------
# helpers


def err_deg(est, truth):
    """Angle (deg) of est ⊗ truth* per sample."""
    return np.degrees(quat_angle(quat_mul(est, quat_conj(truth))))


def component_errors(est, truth):
    """Quaternion component errors as in the paper's Fig. 9(b), with the sign of q aligned."""
    sign = np.sign(np.sum(est * truth, axis=1, keepdims=True))
    return est * sign - truth


def reference_params(frame, **p):
    """The twin's parameter object for the same user-facing parameters as coahrs.estimate."""
    d = coahrs.default_params(variant="paper")
    d.update(p)
    incl = d.pop("mag_inclination_deg")
    mounts = {k: np.eye(3) if d[k] is None else np.asarray(d[k]) for k in ("mount_gyr", "mount_acc", "mount_mag")}
    return reference.ReferenceParams(
        frame=frame, k_sat=np.broadcast_to(d["k_sat"], 3), k_lin=np.broadcast_to(d["k_lin"], 3),
        boundary_layer=d["boundary_layer"], lma_lambda=d["lma_lambda"], lma_alpha=d["lma_alpha"],
        lma_iterations=d["lma_iterations"], mag_weight=d["mag_weight"],
        mag_inclination=np.radians(60.0 if incl is None else incl), mag_inclination_from_data=incl is None,
        init_time=d["init_time_s"], **mounts)


#: The paper's MTi/MTi-G as simulated for its claims: MTi noise densities and bias random walk,
#: and a 0.1 °/s residual constant gyro bias (the datasheet's 1 °/s is the turn-on worst case;
#: paper mode has no bias estimate, see test_robot_path_with_datasheet_bias_stays_bounded).
MTI = sim.SensorModel(gyr_bias_rps=np.radians(0.1))
#: Noise only, no bias: for properties that are not about the bias.
NOISE_ONLY = sim.SensorModel(gyr_bias_rps=0.0, gyr_bias_rw_rps_per_sqrts=0.0)


def random_rotation_matrix(rng):
    q = quat_normalize(rng.normal(size=4))
    from coahrs.quaternion import quat_to_matrix

    return quat_to_matrix(q)


# ---------------------------------------------------------------------------------------------
# the C core against the twin: every class of parameter combination, both frames

CASES = list(itertools.product(
    ["NED", "ENU"],
    ["defaults", "linear_only", "sliding_only", "thick_layer", "lma3_alpha", "fixed_incl", "mount", "quat0",
     "outages", "init_phase", "init_phase_quat0"],
    [True, False],   # with magnetometer
))


def outages(gyr, acc, mag):
    """Accelerometer and magnetometer outages (NaN rows) long enough for the interval cap of
    sensor_interval to bind, and a stretch where the magnetometer has every third row only."""
    acc = acc.copy()
    acc[150:260] = np.nan
    if mag is not None:
        mag = mag.copy()
        mag[300:420] = np.nan
        every_third = mag[450:550:3].copy()
        mag[450:550] = np.nan
        mag[450:550:3] = every_third
    return gyr, acc, mag


@pytest.mark.parametrize("frame,case,with_mag", CASES)
def test_c_core_matches_reference_twin(frame, case, with_mag):
    rng = np.random.default_rng(abs(hash((frame, case, with_mag))) % 2**32)
    rec = sim.make_recording("random", duration_s=6.0, rate_hz=100.0, frame=frame, seed=rng.integers(1 << 30),
                             inclination_deg=rng.uniform(40, 75))
    gyr, acc, mag = rec.gyr, rec.acc, rec.mag if with_mag else None
    params = {
        "defaults": {},
        "linear_only": {"k_sat": 0.0, "k_lin": [2.0, 1.0, 0.5]},
        "sliding_only": {"k_sat": [0.05, 0.1, 0.02], "k_lin": 0.0, "boundary_layer": 0.002},
        "thick_layer": {"k_sat": 0.5, "k_lin": 0.3, "boundary_layer": 0.2},
        "lma3_alpha": {"lma_iterations": 3, "lma_alpha": 0.5, "lma_lambda": 0.1, "mag_weight": 0.3},
        "fixed_incl": {"mag_inclination_deg": 52.0, "k_lin": 3.0},
        "mount": {"mount_gyr": random_rotation_matrix(rng), "mount_acc": random_rotation_matrix(rng),
                  "mount_mag": random_rotation_matrix(rng)},
        "quat0": {},
        "outages": {},
        "init_phase": {"init_time_s": 2.0},
        "init_phase_quat0": {"init_time_s": 3.0},
    }[case]
    if case == "outages":
        gyr, acc, mag = outages(gyr, acc, mag)
    quat0 = quat_normalize(rng.normal(size=4)) if case in ("quat0", "init_phase_quat0") else None
    # Variable time steps exercise the per-sample dt path of the batch loop.
    t = np.cumsum(rng.uniform(0.005, 0.015, size=len(gyr)))
    got, flags = coahrs.estimate(gyr, acc, mag, timestamps_s=t, frame=frame, initial_quat=quat0,
                                 return_flags=True, variant="paper", **params)
    dt = np.empty_like(t)
    dt[1:] = np.diff(t)
    dt[0] = dt[1]
    want, want_flags = reference.estimate(gyr, acc, mag, dt=dt, params=reference_params(frame, **params),
                                          quat0=quat0)
    assert np.abs(got - want).max() < 1e-10
    np.testing.assert_array_equal(flags, want_flags)


# ---------------------------------------------------------------------------------------------
# API properties


@pytest.fixture(scope="module")
def human():
    return sim.make_recording("human", duration_s=20.0, rate_hz=100.0, frame="NED", seed=11)


def test_streaming_equals_batch_bit_for_bit(human):
    batch = coahrs.estimate(human.gyr, human.acc, human.mag, rate_hz=100.0, variant="paper")
    obs = coahrs.Observer(rate_hz=100.0, variant="paper")
    stream = np.array([obs.update(g, a, m) for g, a, m in zip(human.gyr, human.acc, human.mag)])
    np.testing.assert_array_equal(stream, batch)
    np.testing.assert_array_equal(obs.quat, batch[-1])


def test_state_restore_and_pickle_resume_exactly(human):
    n = len(human.gyr)
    full = coahrs.estimate(human.gyr, human.acc, human.mag, rate_hz=100.0, k_lin=0.7, variant="paper")
    obs = coahrs.Observer(rate_hz=100.0, k_lin=0.7, variant="paper")
    first = obs.process(human.gyr[: n // 3], human.acc[: n // 3], human.mag[: n // 3])
    saved = obs.state
    blob = pickle.dumps(obs)
    # Wreck the original, then restore its state.
    obs.process(human.gyr[:50] * 3.0, human.acc[:50], human.mag[:50])
    obs.state = saved
    second = obs.process(human.gyr[n // 3:], human.acc[n // 3:], human.mag[n // 3:])
    np.testing.assert_array_equal(np.vstack([first, second]), full)
    clone = pickle.loads(blob)
    np.testing.assert_array_equal(clone.process(human.gyr[n // 3:], human.acc[n // 3:], human.mag[n // 3:]),
                                  full[n // 3:])


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_init_from_first_sample(frame):
    rec = sim.make_recording("random", duration_s=1.0, rate_hz=100.0, frame=frame, seed=5, sensor=None)
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame=frame, variant="paper")
    assert err_deg(q[:1], rec.quat[:1])[0] < 1e-6
    # 6D: gravity matched exactly on the first sample.
    q6 = coahrs.estimate(rec.gyr, rec.acc, None, rate_hz=100.0, frame=frame, variant="paper")
    up = np.array([0, 0, -1.0]) if frame == "NED" else np.array([0, 0, 1.0])
    from coahrs.quaternion import quat_rotate

    np.testing.assert_allclose(quat_rotate(q6[0], rec.acc[0] / np.linalg.norm(rec.acc[0])), up, atol=1e-12)


def test_rest_reads_up():
    """Specific-force convention: a sensor lying flat, z up, reads +9.81 on z and is level in ENU."""
    n = 50
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    mag = np.tile([0.0, 20.0, -40.0], (n, 1))   # north and down, in ENU body = earth axes
    q = coahrs.estimate(np.zeros((n, 3)), acc, mag, rate_hz=100.0, frame="ENU", variant="paper")
    assert err_deg(q[-1:], np.array([[1.0, 0, 0, 0]]))[0] < 1e-9


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_static_converges_from_far(frame):
    """From initial errors up to 180° at random orientations the estimate converges (eq. 8 read
    as predict-then-correct: with a zero gyro the correction must still act)."""
    rng = np.random.default_rng(2 if frame == "NED" else 3)
    times = []
    for k in range(12):
        traj = sim.stationary(120.0, 100.0, frame=frame, seed=rng.integers(1 << 30))
        rec = sim.simulate(traj, sensor=NOISE_ONLY, seed=rng.integers(1 << 30), inclination_deg=65.0)
        axis = rng.normal(size=3)
        start_err = np.radians(90.0 + 89.9 * k / 11)
        quat0 = quat_mul(quat_from_rotvec(axis / np.linalg.norm(axis) * start_err), rec.quat[0])
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame=frame, initial_quat=quat0,
                            mag_inclination_deg=65.0, variant="paper")
        e = err_deg(q, rec.quat)
        assert e[-1] < 2.0, f"start error {np.degrees(start_err):.1f}°: final error {e[-1]:.2f}°"
        times.append(np.argmax(e < 5.0) / 100.0)
    print(f"\nconvergence time to 5° ({frame}) from 90-180°: median {np.median(times):.1f} s, max {max(times):.1f} s")


def test_robot_path_paper_result():
    """Robot test of the paper (Fig. 9b): quaternion error components within ±0.015 after 2 s,
    default gains, robot-like straight-line paths up to 1 m/s and 20 °/s, 100 Hz, MTi noise
    densities and bias random walk with a 0.1 °/s constant gyro bias (paper mode has no bias
    estimate; with the datasheet's worst-case 1 °/s no gain set reaches ±0.015, see
    docs/algorithm.md). Seeds 100+ are not the ones bench/tune_defaults.py tuned on."""
    worst = []
    for seed in range(100, 112):
        traj = sim.robot_path(90.0, 100.0, frame="NED", seed=seed)
        rec = sim.simulate(traj, sensor=MTI, seed=seed + 10)
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, variant="paper")
        comp = component_errors(q, rec.quat)[200:]
        worst.append(np.abs(comp).max())
    print(f"\nrobot path: worst |quaternion error component| after 2 s per seed: {np.round(worst, 4)}")
    assert max(worst) < 0.015


def test_robot_path_with_datasheet_bias_stays_bounded():
    """With the MTi's worst-case 1 °/s bias the error stays bounded (the sliding term holds any
    bias below 2·k_sat, the linear term the rest), though above the paper's ±0.015."""
    rec = sim.make_recording("robot", duration_s=120.0, rate_hz=100.0, frame="NED", seed=21)
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, variant="paper")
    e = err_deg(q, rec.quat)
    print(f"\nrobot path, 1 °/s bias: max error after 2 s {e[200:].max():.2f}°, last 30 s {e[-3000:].max():.2f}°")
    assert e[200:].max() < 8.0
    assert e[-3000:].max() < 8.0


def test_human_segment_paper_result():
    """Human-segment motions: roll/pitch around 2°, yaw around 3° (paper Section IV-C)."""
    rec = sim.make_recording("human", duration_s=80.0, rate_hz=100.0, frame="NED", seed=4, sensor=MTI)
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, variant="paper")
    d = coahrs.euler_from_quat(q) - coahrs.euler_from_quat(rec.quat)
    d = (d + 180.0) % 360.0 - 180.0
    rms = np.sqrt(np.mean(d[200:] ** 2, axis=0))
    print(f"\nhuman segment: RMS roll/pitch/yaw error {np.round(rms, 2)} deg")
    assert rms[0] < 3.0 and rms[1] < 3.0 and rms[2] < 5.0


def _static_bias_error(k_sat, k_lin, bias_dps, rho):
    traj = sim.stationary(60.0, 100.0, frame="NED", seed=1)
    model = sim.SensorModel.ideal()
    rec = sim.simulate(traj, sensor=model, seed=2, inclination_deg=60.0)
    gyr = rec.gyr + np.radians(bias_dps) * np.array([1.0, -1.0, 1.0]) / np.sqrt(3)
    # lma_lambda tiny and alpha 1: q_m is the true attitude, so only the observer's gains act.
    q = coahrs.estimate(gyr, rec.acc, rec.mag, rate_hz=100.0, k_sat=k_sat, k_lin=k_lin, boundary_layer=rho,
                        lma_lambda=1e-6, lma_iterations=3, mag_inclination_deg=60.0, variant="paper")
    return err_deg(q, rec.quat)[-1000:].mean()


def test_bias_steady_state_error_as_eqs_10_to_13_predict():
    b = np.radians(1.0)
    # Linear term alone: φ̇ = b − k_lin φ  →  φ_ss = b / k_lin.
    lin = _static_bias_error(0.0, 0.5, 1.0, 0.01)
    assert lin == pytest.approx(np.degrees(b / 0.5), rel=0.05)
    # Adding the switching term (b < 2 k_sat, so it can hold the bias): inside the boundary layer
    # the loop gain is k_sat/ρ + k_lin and the error shrinks accordingly.
    both = _static_bias_error(0.02, 0.5, 1.0, 0.01)
    assert both == pytest.approx(np.degrees(b / (0.02 / 0.01 + 0.5)), rel=0.1)
    assert both < 0.5 * lin


def test_bias_saturated_term_reduces_error():
    """With a bias above what the layer absorbs linearly, the sliding term still caps the error."""
    lin = _static_bias_error(0.0, 0.2, 1.0, 0.001)
    sat = _static_bias_error(0.02, 0.2, 1.0, 0.001)
    assert sat < 0.2 * lin


@pytest.mark.parametrize("kind", ["robot", "human"])
def test_rate_independence(kind):
    """The same motion at 50, 100, 286 and 1000 Hz gives errors within a small band."""
    rms = []
    for rate in (50.0, 100.0, 285.714, 1000.0):
        if kind == "robot":
            traj = sim.robot_path(60.0, rate, frame="NED", seed=8)
        else:
            traj = sim.human_segment(60.0, rate, frame="NED", seed=8)
        rec = sim.simulate(traj, sensor=MTI, seed=9)
        # The human motion starts at t = 0, so its first sample is no place to learn the
        # inclination (and the attitude starts off by the linear acceleration's tilt).
        incl = coahrs.inclination_from_data(rec.acc, rec.mag)
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rate, mag_inclination_deg=incl, variant="paper")
        e = err_deg(q, rec.quat)
        rms.append(np.sqrt(np.mean(e[int(2 * rate):] ** 2)))
    print(f"\n{kind}: RMS error at 50/100/286/1000 Hz: {np.round(rms, 3)} deg")
    assert max(rms) - min(rms) < 0.25 * np.mean(rms)


def test_ned_and_enu_results_are_the_same_attitude():
    ned = sim.make_recording("human", duration_s=20.0, rate_hz=100.0, frame="NED", seed=3)
    q_ned = coahrs.estimate(ned.gyr, ned.acc, ned.mag, rate_hz=100.0, frame="NED", variant="paper")
    q_enu = coahrs.estimate(ned.gyr, ned.acc, ned.mag, rate_hz=100.0, frame="ENU", variant="paper")
    assert err_deg(coahrs.ned_to_enu(q_ned), q_enu).max() < 1e-9


def test_output_unit_norm_and_flags_on_bad_samples():
    rec = sim.make_recording("human", duration_s=5.0, rate_hz=100.0, seed=1)
    acc, mag, gyr = rec.acc.copy(), rec.mag.copy(), rec.gyr.copy()
    acc[100] = 0.0
    mag[200] = np.nan
    gyr[300] = np.inf
    q, flags = coahrs.estimate(gyr, acc, mag, rate_hz=100.0, return_flags=True, variant="paper")
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert flags[0] & coahrs.FLAG_INITIALISED
    assert flags[100] & coahrs.FLAG_NO_ACC
    assert flags[200] & coahrs.FLAG_NO_MAG
    assert flags[300] & coahrs.FLAG_BAD_GYR
    assert not np.any(flags[1:99] & (coahrs.FLAG_NO_ACC | coahrs.FLAG_NO_MAG | coahrs.FLAG_BAD_GYR))


def test_mounting_rotation_is_applied_before_fusion():
    """A magnetometer chip mounted with other axes gives the same result once its mounting is given."""
    rec = sim.make_recording("human", duration_s=10.0, rate_hz=100.0, seed=6)
    plain = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, variant="paper")
    chip_to_body = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    mag_chip = rec.mag @ chip_to_body          # body = chip_to_body @ chip  →  chip = chip_to_bodyᵀ body
    mounted = coahrs.estimate(rec.gyr, rec.acc, mag_chip, rate_hz=100.0, mount_mag=chip_to_body, variant="paper")
    assert err_deg(mounted, plain).max() < 1e-9
    unmounted = coahrs.estimate(rec.gyr, rec.acc, mag_chip, rate_hz=100.0, variant="paper")
    assert err_deg(unmounted, rec.quat)[100:].mean() > 10.0


@pytest.mark.parametrize("kwargs,match", [
    ({"k_lin": -1.0}, r"k_lin\[0\] must be in \[0, 1000\]"),
    ({"boundary_layer": 0.0}, r"boundary_layer must be in"),
    ({"lma_alpha": 1.5}, r"lma_alpha must be in"),
    ({"lma_iterations": 0}, r"lma_iterations must be in"),
    ({"lma_iterations": 1.5}, r"lma_iterations must be an integer"),
    ({"mag_inclination_deg": 95.0}, r"mag_inclination_deg must be in \[-90, 90\]"),
    ({"mount_mag": np.eye(3) * 2}, r"mount_mag must be in"),
    ({"mount_acc": np.eye(2)}, r"mount_acc must be a 3x3"),
    ({"k_sat": [1, 2]}, r"k_sat must be a scalar or 3 values"),
    ({"k_lin": "fast"}, r"k_lin must be a scalar or 3 values"),
    ({"lma_lambda": "big"}, r"lma_lambda must be a number"),
    ({"kp": 1.0}, r"unknown parameter 'kp'"),
    ({"frame": "NWU"}, r"frame must be one of"),
    ({"variant": "fancy"}, r"variant must be one of"),
])
def test_parameters_are_validated_with_clear_messages(kwargs, match):
    z = np.zeros((5, 3)) + [0, 0, -9.81]
    with pytest.raises(ValueError, match=match):
        coahrs.estimate(z * 0, z, None, rate_hz=100.0, **{"variant": "paper", **kwargs})


@pytest.mark.parametrize("call,match", [
    (lambda z: coahrs.estimate(z, z[:4], None, rate_hz=100.0, variant="paper"), r"acc has 4 samples but gyr has 5"),
    (lambda z: coahrs.estimate(z[:, :2], z[:, :2], None, rate_hz=100.0, variant="paper"), r"gyr must be shaped \(N, 3\)"),
    (lambda z: coahrs.estimate(z, z, None, variant="paper"), r"exactly one of rate_hz and timestamps_s"),
    (lambda z: coahrs.estimate(z, z, None, rate_hz=-5, variant="paper"), r"rate_hz must be a positive"),
    (lambda z: coahrs.estimate(z, z, None, timestamps_s=np.arange(4.0), variant="paper"), r"timestamps_s must be shaped \(5,\)"),
    (lambda z: coahrs.estimate(z, z, [["a"] * 3] * 5, rate_hz=1.0, variant="paper"), r"mag must be an array of real numbers.*got list"),
    (lambda z: coahrs.estimate(z, z, None, rate_hz=1.0, initial_quat=[0, 0, 0, 0], variant="paper"), r"initial_quat must be"),
])
def test_inputs_are_validated_with_clear_messages(call, match):
    with pytest.raises(ValueError, match=match):
        call(np.zeros((5, 3)) + [0, 0, 9.81])


def test_crossover_frequency_matches_the_linear_analysis():
    """Eqs. 18–21: a small initial error decays with time constant 1/K, K = k_sat/ρ + k_lin."""
    k_sat, k_lin, rho = 0.02, 0.4, 0.05
    K = 2 * np.pi * coahrs.crossover_hz(k_sat, k_lin, rho)
    assert K == pytest.approx(k_sat / rho + k_lin)
    traj = sim.stationary(10.0, 200.0, frame="NED", seed=4)
    rec = sim.simulate(traj, sensor=None, seed=4)
    quat0 = quat_mul(quat_from_rotvec(np.radians([1.0, 0.5, 0.0])), rec.quat[0])   # inside the layer
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=200.0, initial_quat=quat0, k_sat=k_sat, k_lin=k_lin,
                        boundary_layer=rho, lma_lambda=1e-6, lma_iterations=3, mag_inclination_deg=60.0, variant="paper")
    e = err_deg(q, rec.quat)
    tau = (np.argmax(e < e[0] / np.e) + 1) / 200.0
    assert tau == pytest.approx(1.0 / K, rel=0.05)


def test_heading_decays_with_the_lma_damped_loop_gain():
    """With λ comparable to JᵀJ's eigenvalue about the vertical, heading converges at K·G_h, not K."""
    params = dict(k_sat=0.0, k_lin=0.5, lma_lambda=1.0, mag_weight=0.8)
    gains = coahrs.loop_gains(inclination_deg=60.0, **params)
    k_heading = gains.k_rad_s[0]
    assert abs(gains.axes[0] @ [0, 0, 1.0]) > 0.9          # the weakest axis is about the vertical
    assert k_heading < 0.5 * gains.k_rad_s[1]
    traj = sim.stationary(60.0, 100.0, frame="NED", seed=4, start_quat=[1.0, 0, 0, 0])
    rec = sim.simulate(traj, sensor=None, seed=4)
    quat0 = quat_from_rotvec(np.radians([0.0, 0.0, 2.0]))   # 2° of heading error, level
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, initial_quat=quat0,
                        mag_inclination_deg=60.0, variant="paper", **params)
    e = err_deg(q, rec.quat)
    tau = (np.argmax(e < e[0] / np.e) + 1) / 100.0
    assert tau == pytest.approx(1.0 / k_heading, rel=0.1)
