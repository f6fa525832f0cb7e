"""A hinge's axes estimated on the fly from the two gyroscopes (core hinge_axes.c, its twin
coahrs.reference_hinge_axes, a chain's ``estimate_axes``): the core equals the twin on simulated
and recorded data, it finds random hinges' axes within seconds, tells a joint that is no hinge,
and the causal paths (``relative_orientation(joint="hinge")``, a stream of a body model whose
alignments leave the axis open) use it, from the samples so far only."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import coahrs
from coahrs import _core as core
from coahrs import sim
from coahrs.body import load_model, simulate_chain
from coahrs.joint_heading import estimate_chain, heading_offsets, joint_params
from coahrs.quaternion import quat_conj, quat_from_rotvec, quat_mul, quat_rotate
from coahrs.reference_hinge_axes import MISMATCH, READY, ReferenceHingeAxes
from profiles import examples

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
RATE = 100.0


def _knee(seconds, seed=1, bias_dps=0.5):
    model = load_model(MODELS / "knee.toml")
    rec = simulate_chain(model, seconds, RATE, movement="varied", seed=seed,
                         sensor=sim.SensorModel(gyr_bias_rps=np.deg2rad(bias_dps)))
    j = model.joint("knee")
    p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
    axes, signs = j.angle_convention().factors()
    truth = [quat_rotate(quat_conj(rec.mounting[s]), axes[0] * signs[0]) for s in (p, c)]
    return model, rec, p, c, truth


def _angle_deg(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(min(1.0, abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b)))))


def _twin_run(gp, gc, dt):
    ref = ReferenceHingeAxes()
    out = [], [], [], [], []
    for i in range(len(gp)):
        f = ref.update(list(gp[i]), list(gc[i]), float(dt[i]))
        for k, v in enumerate((ref.parent_axis, ref.child_axis, ref.sigma, ref.fit_residual, f)):
            out[k].append(v)
    return tuple(np.array(v) for v in out)


def test_core_equals_its_twin_with_bad_samples():
    _, rec, p, c, _ = _knee(12.0)
    gp, gc = rec.sensors[p].gyr.copy(), rec.sensors[c].gyr.copy()
    gp[300:310] = np.nan                       # NaN rows at the parent
    gc[640] = np.inf                           # an infinite one at the child
    dt = np.full(len(gp), 1 / RATE)
    dt[500], dt[501], dt[502] = 0.0, np.nan, -0.01
    got = core.HingeAxes().update_batch(gp, gc, dt)
    want = _twin_run(gp, gc, dt)
    for g, w in zip(got, want):
        assert np.array_equal(g, w)            # the same operations in the same order: bit for bit
    assert got[4][-1] & READY


def test_core_equals_its_twin_on_the_openaxes_robot():
    from openaxes_fixture import folder_or_skip, oa
    folder = folder_or_skip()
    session = oa.read_session(folder, "circle-150")
    n = int(20 * oa.RATE_HZ)
    gp, gc = session.recordings[oa.PARENT].gyr[:n], session.recordings[oa.CHILD].gyr[:n]
    dt = np.full(len(gp), 1 / oa.RATE_HZ)
    got = core.HingeAxes().update_batch(np.ascontiguousarray(gp), np.ascontiguousarray(gc), dt)
    want = _twin_run(gp, gc, dt)
    for g, w in zip(got[:2], want[:2]):
        assert np.max(np.abs(g - w)) <= 1e-10
    assert np.array_equal(got[4], want[4])
    assert np.any(got[4] & READY)              # the robot's hinge: its axes trusted (for a while at least)


def _hinge_rates(rng, n, noise):
    """Both gyroscopes of a random hinge: the child's rate is the parent's seen through the joint
    plus the joint's rate about the axis (MTi-class noise and a bias of 0.5 °/s each)."""
    t = np.arange(n) / RATE
    jc = rng.normal(size=3)
    jc /= np.linalg.norm(jc)
    mount = quat_from_rotvec(rng.normal(size=3))
    jp = quat_rotate(mount, jc)
    wp = rng.uniform(0.5, 2.0, 3) * np.sin(2 * np.pi * rng.uniform(0.3, 1.0, 3) * t[:, None] + rng.uniform(0, 7, 3))
    f, a = rng.uniform(0.2, 0.9), rng.uniform(0.3, 1.0)
    theta, theta_dot = a * np.sin(2 * np.pi * f * t), a * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    rel = quat_mul(np.broadcast_to(mount, (n, 4)), quat_from_rotvec(np.outer(theta, jc)))
    wc = quat_rotate(quat_conj(rel), wp) + np.outer(theta_dot, jc)
    bias = np.deg2rad(0.5) * rng.choice([-1.0, 1.0], size=(2, 3))
    return (wp + noise * rng.normal(size=wp.shape) + bias[0], wc + noise * rng.normal(size=wc.shape) + bias[1],
            jp, jc)


@examples(25)
@given(seed=st.integers(0, 2 ** 32 - 1))
@example(seed=16384)   # explored: trusted at 3.07 s 8.5° off (within 0.1° by 10 s)
@example(seed=20146)   # explored: the unrelated pair fitted as a hinge from 3.07 to 3.99 s
@example(seed=4566)    # explored: 2.07° off after 10 s
def test_a_random_hinge_is_never_trusted_far_off_and_two_free_segments_are_no_hinge(seed):
    rng = np.random.default_rng(seed)
    n = int(10 * RATE)
    gp, gc, jp, jc = _hinge_rates(rng, n, 0.005)
    pa, ca, sigma, fit, flags = core.HingeAxes().update_batch(gp, gc, np.full(n, 1 / RATE))
    ready = np.nonzero(flags & READY)[0]
    # a hinge is never taken for no hinge, nor trusted before 3 s or far from its axes (a second
    # of a slow movement fits wrong axes as well; a bias of 0.5 °/s tilts the right ones a little).
    # Explored over 5000 random hinges: trusted at most 4.3° off but once, seed 16384, trusted at
    # 3.07 s 8.5° off (a slow movement, a consistent but biased fit; within 0.1° by 10 s)
    assert not np.any(flags & MISMATCH) and np.all(fit[ready] < 0.05)
    assert np.all(ready >= 3 * RATE - 1)
    assert all(_angle_deg(pa[i], jp) < 10.0 and _angle_deg(ca[i], jc) < 10.0 for i in ready)
    if flags[-1] & READY:   # (explored: at most 2.1° after 10 s)
        assert _angle_deg(pa[-1], jp) < 3.0 and _angle_deg(ca[-1], jc) < 3.0
    # the child's rates of another, unrelated movement: not trusted as a hinge by the end (nor, but
    # rarely and briefly, before: explored, seed 20146 fitted one from 3.07 to 3.99 s, flagged from
    # 5.5 s; two slow movements can also leave a fit of 0.05-0.08, unflagged but uncertain)
    other = _hinge_rates(np.random.default_rng(seed + 1), n, 0.005)[1]
    flags = core.HingeAxes().update_batch(gp, other, np.full(n, 1 / RATE))[4]
    assert not flags[-1] & READY and np.mean((flags & READY) != 0) < 0.2


def test_two_freely_moving_segments_are_said_to_be_no_hinge():
    flagged = []
    for seed in range(20):
        gp = _hinge_rates(np.random.default_rng(seed), int(10 * RATE), 0.005)[0]
        other = _hinge_rates(np.random.default_rng(seed + 1000), int(10 * RATE), 0.005)[1]
        flags = core.HingeAxes().update_batch(gp, other, np.full(len(gp), 1 / RATE))[4]
        flagged.append(bool(np.all(flags[int(5 * RATE):] & MISMATCH)))
    assert np.mean(flagged) >= 0.8


def test_most_random_hinges_are_trusted_within_seconds():
    firsts = []
    for seed in range(40):
        gp, gc, jp, jc = _hinge_rates(np.random.default_rng(seed), int(10 * RATE), 0.005)
        flags = core.HingeAxes().update_batch(gp, gc, np.full(len(gp), 1 / RATE))[4]
        ready = np.nonzero(flags & READY)[0]
        firsts.append(ready[0] / RATE if len(ready) else np.inf)
    # the rest: slow movements that leave two distinct pairs of axes fitting alike (ambiguous)
    assert np.median(firsts) <= 3.5 and np.mean(np.isfinite(firsts)) >= 0.9


@pytest.mark.parametrize("mag", [False, True])
def test_the_chain_with_estimated_axes_equals_its_twin(mag):
    from coahrs.observer import core_params
    from coahrs.reference_joint import ReferenceChain
    _, rec, p, c, truth = _knee(6.0)
    sensors = [(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None) for s in (p, c)]
    out = estimate_chain(sensors, [-1, 0], [None, joint_params("hinge", estimate_axes=1)], rate_hz=RATE,
                         frame="ENU")
    ref = ReferenceChain([-1, 0], core_params("ENU", "extended"), [None, ("hinge", None, None, math.pi / 2)])
    for t in range(len(rec)):
        ref.update([s[0][t] for s in sensors], [s[1][t] for s in sensors],
                   None if not mag else [s[2][t] for s in sensors], 1 / RATE)
        assert np.max(np.abs(np.array(ref.quat) - out.quat[t])) <= 1e-10, t
        assert list(ref.joint_flags) == list(out.joint_flags[t]), t
    assert out.joint_flags[-1, 1] & core.JOINT_FLAG_AXES_ESTIMATED
    assert _angle_deg(out.axes[1][0], truth[0]) < 1.0 and _angle_deg(out.axes[1][1], truth[1]) < 1.0
    assert out.axes[0] is None and np.isnan(out.axes_sigma_deg[0]) and out.axes_sigma_deg[1] < 1.0


def test_relative_orientation_estimates_a_hinge_causally():
    _, rec, p, c, truth = _knee(60.0, seed=2)
    ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in (p, c)]
    whole = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE, joint="hinge", frame="ENU", full_output=True)
    k = int(20 * RATE)
    part = coahrs.relative_orientation(*[(g[:k], a[:k], None) for g, a, _ in ins], rate_hz=RATE, joint="hinge",
                                       frame="ENU")
    assert np.array_equal(part, whole.quat[:k])      # the first 20 s do not depend on what follows
    assert _angle_deg(whole.parent_axis, truth[0]) < 0.5 and _angle_deg(whole.child_axis, truth[1]) < 0.5
    flags = whole.offsets.flags
    first = np.argmax(flags & core.JOINT_FLAG_AXES_ESTIMATED > 0) / RATE
    assert 3.0 <= first <= 5.0 and not np.any(flags[: int(first * RATE)] & core.JOINT_FLAG_CONSTRAINED)


def test_a_hinge_whose_axes_the_movement_does_not_determine_is_warned_about():
    n = 500
    still = (np.zeros((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1)), None)
    with pytest.warns(UserWarning, match="did not determine the hinge's axes"):
        out = coahrs.relative_orientation(still, still, rate_hz=RATE, joint="hinge", full_output=True)
    assert np.all(np.isnan(out.parent_axis)) and np.all(np.isfinite(out.quat))
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # with axes given: no warning
        coahrs.relative_orientation(still, still, rate_hz=RATE, joint="hinge", axes=((0, 0, 1), (0, 0, 1)))


def test_estimate_axes_is_refused_where_it_cannot_work():
    with pytest.raises(ValueError, match="estimate_axes"):
        joint_params("ball", estimate_axes=1)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (10, 1))
    with pytest.raises(ValueError, match="heading_offsets does not see"):
        heading_offsets(q, q, params=joint_params("hinge", estimate_axes=1), dt_s=0.01)
    with pytest.raises(ValueError, match="mismatch_ratio"):
        core.HingeAxes({"mismatch_ratio": 0.0})
    with pytest.raises(ValueError, match="finite and not zero"):
        core.JointHeading(joint_params("hinge", estimate_axes=1)).set_axes((0, 0, 0), (0, 0, 1))


def test_a_stream_of_a_model_whose_alignments_leave_the_hinge_axis_open_estimates_it():
    from coahrs.body import JointsObserver, SegmentAlignment, estimate_joints, session_from_recordings
    from coahrs.io import Recording
    model, rec, p, c, truth = _knee(90.0, seed=3)
    session = session_from_recordings({s: Recording(gyr=rec.sensors[s].gyr, acc=rec.sensors[s].acc, mag=None,
                                                    t_s=rec.t_s, rate_hz=RATE) for s in model.sensors})
    # a standing pose fixes each segment's long axis (Y) only: the knee's axis (Z) is left open
    open_ = {s.name: SegmentAlignment(rec.mounting[s.sensor], "pose", s.sensor, s.name, free_axis=np.array([0.0, 1, 0]))
             for s in model.segments}
    res = estimate_joints(model, session, alignments=open_, frame="ENU")
    assert res.constraints["knee"]["estimate_axes"] == 1
    err = (res.angles_deg["knee"] - rec.joint_angles_deg["knee"] + 180) % 360 - 180
    assert np.sqrt(np.mean(err[rec.t_s > 10] ** 2)) < 2.0
    obs = JointsObserver(model, open_, frame="ENU")        # no recording: the same on the fly
    dt = np.diff(session.t_s, prepend=session.t_s[0] - 1 / RATE)
    streamed = np.array([obs.update({s: tuple(None if v is None else v[i] for v in session.inputs(s))
                                     for s in model.sensors}, dt_s=dt[i])["knee"] for i in range(600)])
    assert np.array_equal(streamed, res.angles_deg["knee"][:600])
