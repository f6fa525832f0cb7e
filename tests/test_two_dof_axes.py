"""A 2-DoF joint's axes on the fly (issue 16), in the C core: ``core/src/two_dof_axes.c`` fits them
(Laidig 2022) on the last 30 s of the two sensors' rates and own attitudes, and the chain
(``coahrs_chain_update_fitting``) hands the accepted fits to the joint, which measures nothing
before. Tested here: the C fit against its NumPy twin (``two_dof_axes_laidig2022``) within the
solver's tolerance, the chain fitting as it goes against its twin (``ReferenceChain`` with
``ReferenceTwoDofAxes``) within 1e-10; causal, the same streamed in chunks as in one call, resumed
from a saved state bit for bit, used by the causal ``relative_orientation(joint="2dof")`` and by a
stream of a body model whose alignments leave the elbow's axes open."""

from __future__ import annotations

import importlib.util
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import coahrs
from coahrs import _core as core
from coahrs import sim
from coahrs.body.two_dof_axes import two_dof_axes_laidig2022
from coahrs.joint_heading import ChainObserver, estimate_chain, joint_params
from coahrs.observer import core_params
from coahrs.reference_joint import ReferenceChain
from coahrs.reference_two_dof_axes import ReferenceTwoDofAxes
from coahrs.quaternion import quat_conj, quat_mul

ROOT = Path(__file__).resolve().parents[1]
RATE = 100.0
SENSOR = sim.SensorModel(gyr_bias_rps=np.deg2rad(0.5))


def _bench_cases():
    # the benchmark's elbow: both axes moved independently and widely (the simulator's own
    # movements leave the second axis undetermined), one scenario for the bench and the tests
    spec = importlib.util.spec_from_file_location("joint_heading_cases", ROOT / "bench" / "joint_heading_cases.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("joint_heading_cases", mod)
    spec.loader.exec_module(mod)
    return mod


JHC = _bench_cases()


def _elbow(seed, seconds):
    recs, j1, j2, mountings, angles = JHC.elbow_session(seed, seconds, SENSOR)
    return [(r.gyr, r.acc, None) for r in recs], (j1, j2), mountings, angles


def _angle_deg(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(min(1.0, abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b)))))


def _joint_angle_error_deg(rel, mountings, angles):
    q_seg = quat_mul(quat_mul(mountings[0], rel), quat_conj(mountings[1]))
    return (JHC.ELBOW.angles(q_seg) - angles + 180.0) % 360.0 - 180.0


OPEN_2DOF = joint_params("2dof", estimate_axes=1)


# ----------------------------------------------------------------------------------------------
# The core: axes set by the caller
# ----------------------------------------------------------------------------------------------

def test_the_chain_with_2dof_axes_set_by_the_caller_equals_its_twin():
    ins, (j1, j2), _, _ = _elbow(0, 8.0)
    # the C chain without its own fit (coahrs_chain_update): the axes come from the caller only
    chain = core.Chain([-1, 0], core_params("ENU", "extended"), [joint_params("ball"), OPEN_2DOF],
                       fit_two_dof_axes=False)
    ref = ReferenceChain([-1, 0], core_params("ENU", "extended"), [None, ("2dof", None, None, math.pi / 2)])
    set_at, gamma = 300, math.radians(88.0)
    for t in range(len(ins[0][0])):
        if t == set_at:
            chain.set_joint_axes(1, list(j1), list(j2), gamma)
            ref.set_joint_axes(1, tuple(j1 / np.linalg.norm(j1)), tuple(j2 / np.linalg.norm(j2)), gamma)
            chain.set_joint_delta(1, 0.3, math.radians(5.0))
            ref.set_joint_delta(1, 0.3, math.radians(5.0))
        g = np.ascontiguousarray([[s[0][t] for s in ins]])
        a = np.ascontiguousarray([[s[1][t] for s in ins]])
        q, _, jf, _, _, _ = chain.update_batch(g, a, None, np.full(1, 1 / RATE))
        ref.update(g[0], a[0], None, 1 / RATE)
        assert np.max(np.abs(np.array(ref.quat) - q[0])) <= 1e-10, t
        assert int(ref.joint_flags[1]) == int(jf[0, 1]), t
        if t < set_at:   # nothing measured before the axes
            assert not jf[0, 1] & (core.JOINT_FLAG_CONSTRAINED | core.JOINT_FLAG_AXES_ESTIMATED)
    assert jf[0, 1] & core.JOINT_FLAG_ACQUIRED and jf[0, 1] & core.JOINT_FLAG_AXES_ESTIMATED


def test_set_joint_axes_is_refused_where_there_is_no_such_joint():
    obs = ChainObserver([-1, 0, 0], [None, OPEN_2DOF, None], RATE)
    for sensor in (0, 2, 3, -1):       # the root, a ball joint, out of range
        with pytest.raises(ValueError, match="no hinge or 2-DoF joint"):
            obs.set_joint_axes(sensor, (1, 0, 0), (0, 1, 0))
    with pytest.raises(ValueError, match="child_axis must be 3 finite numbers"):
        obs.set_joint_axes(1, (1, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="outside"):
        obs.set_joint_axes(1, (1, 0, 0), (0, 1, 0), axis_angle_deg=190.0)
    with pytest.raises(ValueError, match="sigma is not a positive"):
        obs.set_joint_delta(1, 0.0, 0.0)
    with pytest.raises(ValueError, match="no hinge or 2-DoF joint"):
        obs.set_joint_delta(2, 0.0, 1.0)
    with pytest.raises(ValueError, match="estimate_axes"):
        joint_params("ball", estimate_axes=1)


# ----------------------------------------------------------------------------------------------
# The C fit and its NumPy twin
# ----------------------------------------------------------------------------------------------

# The fit's own tolerance: Levenberg–Marquardt stops at a step below 1e-10 (or after 25
# iterations), so two implementations that round differently agree to about that; measured on
# accepted fits of these windows 1e-12–3e-10 rad. (A fit the movement leaves undetermined, which
# is refused, need not converge in 25 iterations, and there the two paths part: 6D attitudes fitted
# with δ = 0, seeds 1 and 3, differed by up to 1e-2 with the same verdict.)
FIT_TWIN_TOL = 1e-9


def _window(seed, seconds):
    """An elbow's rows (25 Hz) of rates and own 6D attitudes, as the chain's window holds them."""
    recs, _, _, _, _ = JHC.elbow_session(seed, seconds, SENSOR)
    q = [coahrs.estimate(r.gyr, r.acc, None, rate_hz=RATE, frame="ENU") for r in recs]
    return np.ascontiguousarray(np.column_stack([recs[0].gyr[::4], recs[1].gyr[::4], q[0][::4], q[1][::4]]))


@pytest.mark.parametrize("seed, heading_offset", [(0, True), (1, True), (2, False)])
def test_the_c_fit_equals_its_numpy_twin(seed, heading_offset):
    rows = _window(seed, 20.0)
    py = two_dof_axes_laidig2022(rows[:, 0:3], rows[:, 3:6], rows[:, 6:10], rows[:, 10:14],
                                 heading_offset=heading_offset, strict=False)
    c = core.two_dof_axes_fit(rows, heading_offset)
    q = py.quality
    assert c["problems"] == 0 and not py.problems
    np.testing.assert_allclose(c["parent_axis"], py.parent_axis, rtol=0, atol=FIT_TWIN_TOL)
    np.testing.assert_allclose(c["child_axis"], py.child_axis, rtol=0, atol=FIT_TWIN_TOL)
    assert abs(c["axes_angle"] - math.radians(q["axes_angle_deg"])) < FIT_TWIN_TOL
    assert abs(c["heading_offset"] - math.radians(q["heading_offset_deg"])) < FIT_TWIN_TOL
    for key in ("excitation", "orientation_residual_rms", "rate_residual_rms"):
        want = q[key] if key == "excitation" else math.radians(q[key + ("_deg" if "orient" in key else "_dps")])
        assert abs(c[key] - want) < FIT_TWIN_TOL, key
    assert abs(c["axis_std_parent"] - math.radians(q["axis_std_deg_parent"])) < FIT_TWIN_TOL
    assert c["samples_used"] == q["samples_used"] == len(rows)
    # from a start (the next fit of the window): the same refinement
    start = (py.parent_axis, py.child_axis, py.heading_offset_deg, q["axes_angle_deg"])
    py2 = two_dof_axes_laidig2022(rows[:, 0:3], rows[:, 3:6], rows[:, 6:10], rows[:, 10:14],
                                  heading_offset=heading_offset, strict=False, start=start)
    c2 = core.two_dof_axes_fit(rows, heading_offset, tuple(py.parent_axis) + tuple(py.child_axis) +
                               (math.radians(py.heading_offset_deg), math.radians(q["axes_angle_deg"])))
    np.testing.assert_allclose(c2["parent_axis"], py2.parent_axis, rtol=0, atol=10 * FIT_TWIN_TOL)
    np.testing.assert_allclose(c2["child_axis"], py2.child_axis, rtol=0, atol=10 * FIT_TWIN_TOL)


def test_the_float_fit_agrees_with_the_double_one():
    from coahrs import _core_f as core_f
    rows = _window(2, 20.0)
    d = core.two_dof_axes_fit(rows, True)
    f = core_f.two_dof_axes_fit(rows.astype(np.float32), True)
    assert d["problems"] == f["problems"] == 0
    assert _angle_deg(d["parent_axis"], f["parent_axis"]) < 0.2 and _angle_deg(d["child_axis"], f["child_axis"]) < 0.2
    assert abs(math.degrees(d["heading_offset"] - f["heading_offset"])) < 0.2


def test_a_chain_fitting_its_2dof_axes_equals_its_twin():
    # within 1e-10 until the first fit, then within the fits' own agreement (FIT_TWIN_TOL: two
    # Levenberg-Marquardt runs that round differently; measured 2.2e-10 on this elbow)
    ins, _, _, _ = _elbow(0, 14.0)
    obs = ChainObserver([-1, 0], [None, OPEN_2DOF], RATE, frame="ENU")
    ref = ReferenceChain([-1, 0], core_params("ENU", "extended"), [None, ("2dof", None, None, math.pi / 2)])
    fits = [ReferenceTwoDofAxes(1)]
    for t in range(len(ins[0][0])):
        g, a = [s[0][t] for s in ins], [s[1][t] for s in ins]
        q = obs.update(g, a)
        ref.update_fitting(fits, g, a, None, 1 / RATE)
        tol = 1e-10 if fits[0].fit is None else FIT_TWIN_TOL
        assert np.max(np.abs(np.array(ref.quat) - q)) <= tol, t
        assert int(ref.joint_flags[1]) == int(obs.joint_flags[1]), t
    assert fits[0].fit is not None and obs.joint_flags[1] & core.JOINT_FLAG_AXES_ESTIMATED


# ----------------------------------------------------------------------------------------------
# The chain: the fit on the fly
# ----------------------------------------------------------------------------------------------

# Measured (elbow, 6D, 0.5 °/s bias, seeds 0-3, 60 s): axes first set, and the heading acquired
# from the fit's offset, at 2.0-4.0 s; joint-angle RMS after 10 s 0.3-1.2°; at the end both axes
# within 1.1°, their fit's standard deviation 0.1-0.2°.
FIRST_AXES_S = 4.5
RMS_AFTER_10S_DEG = 1.5
AXES_END_DEG = 2.0


@pytest.fixture(scope="module")
def elbows():
    out = []
    for seed in range(3):
        ins, truth, mountings, angles = _elbow(seed, 60.0)
        est = estimate_chain(ins, [-1, 0], [None, OPEN_2DOF], rate_hz=RATE, frame="ENU")
        out.append((ins, truth, mountings, angles, est))
    return out


def test_the_axes_are_fitted_within_seconds_and_hold_the_joint(elbows):
    t = np.arange(len(elbows[0][3])) / RATE
    for ins, (j1, j2), mountings, angles, est in elbows:
        flags = est.joint_flags[:, 1]
        first = np.argmax(flags & core.JOINT_FLAG_AXES_ESTIMATED != 0) / RATE
        assert 2.0 <= first <= FIRST_AXES_S
        rel = quat_mul(quat_conj(est.quat[:, 0]), est.quat[:, 1])
        err = _joint_angle_error_deg(rel, mountings, angles)
        assert np.sqrt(np.mean(err[t > 10.0] ** 2, axis=0)).max() < RMS_AFTER_10S_DEG
        assert _angle_deg(est.axes[1][0], j1) < AXES_END_DEG and _angle_deg(est.axes[1][1], j2) < AXES_END_DEG
        assert np.isfinite(est.axes_sigma_deg[1]) and est.axes_sigma_deg[1] < 1.0
        assert not np.any(est.mismatch[t > 10.0, 1])


def test_streaming_in_chunks_and_resuming_a_saved_state_equal_one_call(elbows):
    ins, _, _, _, whole = elbows[0]
    gyr = np.stack([s[0] for s in ins], axis=1)
    acc = np.stack([s[1] for s in ins], axis=1)
    obs = ChainObserver([-1, 0], [None, OPEN_2DOF], RATE, frame="ENU")
    rng = np.random.default_rng(5)
    cuts = np.unique(np.concatenate([[0, len(gyr)], rng.integers(1, len(gyr), 40), [199, 200, 201, 399, 400]]))
    parts, saved, resume_at = [], None, int(cuts[len(cuts) // 2])
    for a, b in zip(cuts[:-1], cuts[1:]):
        if a == resume_at:
            saved = obs.state
        parts.append(obs.process(gyr[a:b], acc[a:b]).quat)
    np.testing.assert_array_equal(np.concatenate(parts), whole.quat)
    fresh = ChainObserver([-1, 0], [None, OPEN_2DOF], RATE, frame="ENU")
    fresh.state = saved
    np.testing.assert_array_equal(fresh.process(gyr[resume_at:], acc[resume_at:]).quat, whole.quat[resume_at:])
    one = ChainObserver([-1, 0], [None, OPEN_2DOF], RATE, frame="ENU")
    for k in range(450):                        # one step at a time, across the first fits
        np.testing.assert_array_equal(one.update(gyr[k], acc[k]), whole.quat[k])
    with pytest.raises(ValueError, match="another chain"):
        fresh.state = ChainObserver([-1, 0], [None, None], RATE).state    # no fit's window in it


def test_relative_orientation_fits_2dof_axes_causally(elbows):
    ins, (j1, j2), mountings, angles, est = elbows[1]
    whole = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE, joint="2dof", frame="ENU", full_output=True)
    np.testing.assert_array_equal(whole.quat, quat_mul(quat_conj(est.quat[:, 0]), est.quat[:, 1]))
    k = int(20 * RATE)
    part = coahrs.relative_orientation(*[(g[:k], a[:k], None) for g, a, _ in ins], rate_hz=RATE, joint="2dof",
                                       frame="ENU")
    assert np.array_equal(part, whole.quat[:k])      # the first 20 s do not depend on what follows
    assert _angle_deg(whole.parent_axis, j1) < AXES_END_DEG and _angle_deg(whole.child_axis, j2) < AXES_END_DEG


def test_a_movement_that_never_determines_the_axes_is_warned_about_and_searched_seldom():
    n = int(34 * RATE)
    rng = np.random.default_rng(1)
    # the two sensors turn as one (the joint never moves): no axes can be told
    gyr = np.cumsum(rng.normal(0, 0.02, (n, 3)), axis=0) % 1.0
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    with pytest.warns(UserWarning, match="did not determine the 2-DoF joint's axes"):
        out = coahrs.relative_orientation((gyr, acc, None), (gyr, acc, None), rate_hz=RATE, joint="2dof",
                                          full_output=True)
    assert np.all(np.isnan(out.parent_axis)) and np.all(np.isfinite(out.quat))
    # searched at 2, 4, 8, 16 and 32 s of data (then every 30 s): 5 searches in 34 s, not 17
    chain = core.Chain([-1, 0], core_params("NED", "extended"), [joint_params("ball"), OPEN_2DOF])
    g2 = np.ascontiguousarray(np.stack([gyr, gyr], axis=1))
    chain.update_batch(g2, np.ascontiguousarray(np.stack([acc, acc], axis=1)), None, np.full(n, 1 / RATE))
    joint = chain.joint_axes()[1]
    assert joint["fits_refused"] == 5 and joint["fit"] is None and joint["sigma"] == math.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # with axes given: no warning
        coahrs.relative_orientation((gyr, acc, None), (gyr, acc, None), rate_hz=RATE, joint="2dof",
                                    axes=((0, 0, 1), (1, 0, 0)))


def test_a_stream_of_a_model_whose_alignments_leave_the_elbow_axes_open_fits_them():
    from coahrs.body import JointsObserver, SegmentAlignment, estimate_joints, load_model, session_from_recordings
    from coahrs.io import Recording
    model = load_model(ROOT / "examples" / "models" / "arm.toml")
    j = model.joint("elbow")
    ins, _, mountings, angles = _elbow(2, 40.0)
    sensors = {model.segment(j.parent).sensor: ins[0], model.segment(j.child).sensor: ins[1]}
    t = np.arange(len(angles)) / RATE
    session = session_from_recordings({s: Recording(gyr=v[0], acc=v[1], mag=None, t_s=t, rate_hz=RATE)
                                       for s, v in sensors.items()})
    # an alignment that fixes only each segment's long axis (Y) leaves both elbow axes open
    segs = {model.segment(j.parent).sensor: (model.segment(j.parent).name, mountings[0]),
            model.segment(j.child).sensor: (model.segment(j.child).name, mountings[1])}
    open_ = {name: SegmentAlignment(m, "pose", s, name, free_axis=np.array([0.0, 1, 0])) for s, (name, m) in segs.items()}
    res = estimate_joints(model, session, alignments=open_, frame="ENU")
    assert res.constraints["elbow"]["estimate_axes"] == 1
    err = (res.angles_deg["elbow"] - angles + 180) % 360 - 180
    assert np.sqrt(np.mean(err[t > 10] ** 2, axis=0)).max() < RMS_AFTER_10S_DEG
    obs = JointsObserver(model, open_, frame="ENU")        # no recording: the same on the fly
    dt = np.diff(session.t_s, prepend=session.t_s[0] - 1 / RATE)
    streamed = np.array([obs.update({s: tuple(None if v is None else v[i] for v in session.inputs(s))
                                     for s in model.sensors}, dt_s=dt[i])["elbow"] for i in range(700)])
    np.testing.assert_array_equal(streamed, res.angles_deg["elbow"][:700])


@pytest.mark.parametrize("kind", ["nan", "gap", "saturated"])
def test_a_fault_at_one_sensor_leaves_the_fitted_joint_as_accurate_as_before(kind, elbows):
    # a NaN burst or a saturated gyroscope (its range known) at the child for 0.5 s, or a 2-s gap
    # of the one clock, at 12 s (after the first fit): everything stays finite; the child's
    # observer levels itself half a second after the outage or starts again after the gap
    # (INITIALISED), the joint restarts its offset and the fit its window there
    # (coahrs_joint_heading_restart, coahrs_two_dof_axes_restart), and from 20 s after the fault
    # the joint angle is within 1° of the clean run's and within 1.5° of the same chain's with the
    # true axes given (seeds 0-2: 0.35-0.93° against 0.38-0.66° clean; 0.47-1.36° against
    # 0.53-0.98° before the bias filter stopped measuring over the levelling's window; before the
    # levelling and the restarts 1.4-7.1°).
    ins, (j1, j2), mountings, angles, clean = elbows[0]
    gyr = [s[0].copy() for s in ins]
    acc = [s[1] for s in ins]
    t = np.arange(len(angles)) / RATE
    start, stop = int(12 * RATE), int(12.5 * RATE)
    kw = {}
    if kind == "nan":
        gyr[1][start:stop] = np.nan
    elif kind == "saturated":
        gyr[1][start:stop] = np.deg2rad(2000.0)
        kw = {"gyr_range_dps": 1000.0}
    else:
        t[start:] += 2.0
    late = np.arange(len(t)) >= stop + int(20 * RATE)

    def run(joint):
        out = estimate_chain([(g, a, None) for g, a in zip(gyr, acc)], [-1, 0], [None, joint], timestamps_s=t,
                             frame="ENU", **kw)
        assert np.all(np.isfinite(out.quat)) and np.all(np.isfinite(out.delta_rad))
        return out

    def rms(est):
        err = _joint_angle_error_deg(quat_mul(quat_conj(est.quat[:, 0]), est.quat[:, 1]), mountings, angles)
        return np.sqrt(np.mean(err[late] ** 2, axis=0)).max()
    fitted = run(OPEN_2DOF)
    assert rms(fitted) < rms(run(joint_params("2dof", j1, j2))) + 1.5
    assert rms(fitted) < rms(clean) + 1.0
    assert fitted.axes[1] is not None and np.all(fitted.joint_flags[late, 1] & core.JOINT_FLAG_ACQUIRED)
