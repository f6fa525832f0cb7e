"""The heading through joints (core joint_heading.c / chain.c, coahrs.joint_heading, its twin
coahrs.reference_joint): the C core equals the twin, the constraint finds the offset, the chain
streams as it runs in one batch and resumes from a saved state, bad samples at one sensor do not
spread, and relative_orientation(joint=...) holds the relative heading where each sensor alone
drifts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import coahrs
from coahrs import _core as core
from coahrs import sim
from coahrs.body import hinge_axes_seel2012, load_model, simulate_chain
from coahrs.joint_heading import apply_heading, estimate_chain, heading_offsets, joint_params
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul, quat_rotate
from coahrs.reference_joint import JOINT_TYPES, ReferenceJointHeading
from profiles import examples

from pathlib import Path

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
RATE = 100.0


def _true_axis(rec, joint, k, side):
    j = rec.model.joint(joint)
    axes, signs = j.angle_convention().factors()
    s = rec.model.segment(j.parent if side == "parent" else j.child).sensor
    return quat_rotate(quat_conj(rec.mounting[s]), axes[k] * signs[k])


def _case(kind, seed=3, duration_s=40.0):
    file, joint, k2 = {"hinge": ("knee.toml", "knee", 0), "2dof": ("arm.toml", "elbow", 1),
                       "ball": ("arm.toml", "elbow", 1)}[kind]
    model = load_model(MODELS / file)
    rec = simulate_chain(model, duration_s, RATE, movement="varied", seed=seed,
                         sensor=sim.SensorModel(gyr_bias_rps=np.deg2rad(0.5)))
    j = model.joint(joint)
    p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
    return rec, joint, p, c, _true_axis(rec, joint, 0, "parent"), _true_axis(rec, joint, k2, "child")


@pytest.mark.parametrize("kind", JOINT_TYPES)
def test_core_equals_its_twin_with_bad_samples_and_a_flipped_axis(kind):
    rec, joint, p, c, jp, jc = _case(kind)
    qp = coahrs.estimate(rec.sensors[p].gyr, rec.sensors[p].acc, None, rate_hz=RATE, frame="ENU")
    qc = coahrs.estimate(rec.sensors[c].gyr, rec.sensors[c].acc, None, rate_hz=RATE, frame="ENU")
    n = qp.shape[0]
    dt = np.full(n, 1.0 / RATE)
    dt[100:105] = np.nan           # bad time steps
    dt[300] = -0.01
    qp[200] = np.nan               # a NaN row at the parent
    qc[250:260] = np.inf           # and at the child
    target = np.full(n, np.nan)
    target[2000:2500] = 0.3        # the two fields agree for a while
    params = joint_params(kind, jp, -jc)   # the child axis of the other sign: the hinge turns it
    d, f, r, s = core.JointHeading(params).update_batch(qp, qc, dt, target)
    ref = ReferenceJointHeading(kind, params["parent_axis"], params["child_axis"], params["axis_angle"])
    for i in range(n):
        flags = ref.update(qp[i], qc[i], dt[i], None if np.isnan(target[i]) else target[i])
        assert flags == f[i], i
        assert abs(ref.delta - d[i]) <= 1e-10 and abs(ref.residual - r[i]) <= 1e-10, i
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(r))
    if kind == "hinge":
        assert np.count_nonzero(f & core.JOINT_FLAG_SIGN_FLIPPED) == 1


def test_core_equals_its_twin_on_the_openaxes_robot():
    from openaxes_fixture import folder_or_skip, oa
    folder = folder_or_skip()
    session = oa.read_session(folder, "circle-150")
    rp, rc = session.recordings[oa.PARENT], session.recordings[oa.CHILD]
    qp = coahrs.estimate(rp.gyr, rp.acc, None, rate_hz=oa.RATE_HZ)
    qc = coahrs.estimate(rc.gyr, rc.acc, None, rate_hz=oa.RATE_HZ)
    axes = hinge_axes_seel2012(rp.gyr, rc.gyr, rate_hz=oa.RATE_HZ, strict=False)
    params = joint_params("hinge", axes.parent_axis, axes.child_axis)
    n = qp.shape[0]
    d, f, r, s = core.JointHeading(params).update_batch(qp, qc, np.full(n, 1 / oa.RATE_HZ), np.full(n, np.nan))
    ref = ReferenceJointHeading("hinge", params["parent_axis"], params["child_axis"])
    rd = np.empty(n)
    for i in range(n):
        ref.update(qp[i], qc[i], 1 / oa.RATE_HZ)
        rd[i] = ref.delta
    assert np.max(np.abs(rd - d)) <= 1e-10


def _hinge_stream(rng, n, delta0, jp, jc, tilt_rate):
    """Attitudes of a perfect hinge: the child turned about the common axis by a varying angle,
    its heading off by ``delta0``."""
    t = np.arange(n) / RATE
    w = rng.normal(size=3)
    parent = quat_from_rotvec(np.outer(np.sin(tilt_rate * t), w))
    # the rotation taking jc onto jp
    v = np.cross(jc, jp)
    ang = math.atan2(np.linalg.norm(v), float(np.dot(jc, jp)))
    align = quat_from_rotvec(v / max(np.linalg.norm(v), 1e-12) * ang)
    theta = 0.8 * np.sin(0.7 * t)
    child = quat_mul(quat_mul(parent, np.broadcast_to(align, (n, 4))), quat_from_rotvec(np.outer(theta, jc)))
    rz = np.array([math.cos(-delta0 / 2), 0.0, 0.0, math.sin(-delta0 / 2)])
    return parent, quat_mul(np.broadcast_to(rz, (n, 4)), child)


@examples(30)
@given(seed=st.integers(0, 2 ** 32 - 1), delta0=st.floats(-3.1, 3.1))
def test_a_perfect_hinge_gives_its_heading_offset(seed, delta0):
    rng = np.random.default_rng(seed)
    jp, jc = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
    qp, qc = _hinge_stream(rng, 600, delta0, jp, jc, 0.5)
    out = heading_offsets(qp, qc, params=joint_params("hinge", jp, jc), dt_s=1 / RATE)
    assert abs(math.remainder(out.delta_rad[-1] - delta0, 2 * math.pi)) < 1e-3
    assert not out.mismatch[-1]
    turned = apply_heading(qc, out.delta_rad)
    # the axis is one line again
    a, b = quat_rotate(qp[-1], jp), quat_rotate(turned[-1], jc)
    assert np.degrees(math.acos(min(1.0, float(np.dot(a, b))))) < 0.1


def test_a_ball_joint_holds_its_offset_with_growing_uncertainty_and_follows_agreeing_fields():
    rng = np.random.default_rng(1)
    jp = jc = np.array([0.0, 0.0, 1.0])
    qp, qc = _hinge_stream(rng, 1000, 0.5, jp, jc, 0.3)
    out = heading_offsets(qp, qc, params=joint_params("ball"), dt_s=1 / RATE)
    assert np.all(out.delta_rad == 0.0)
    target = np.full(1000, np.nan)
    target[200:] = 0.4
    out = heading_offsets(qp, qc, params=joint_params("ball"), dt_s=1 / RATE, delta_target_rad=target)
    assert abs(out.delta_rad[-1] - 0.4) < 0.01 and out.delta_rad[199] == 0.0
    # fields that agree, then not: the offset is held and its uncertainty grows
    target[600:] = np.nan
    out = heading_offsets(qp, qc, params=joint_params("ball"), dt_s=1 / RATE, delta_target_rad=target)
    assert np.all(out.delta_rad[600:] == out.delta_rad[599]) and abs(out.delta_rad[599] - 0.4) < 0.01
    assert np.all(np.diff(out.delta_sigma_deg[600:]) > 0) and out.delta_sigma_deg[-1] > 1.3 * out.delta_sigma_deg[599]
    assert np.all(out.delta_sigma_deg[:200] == 180.0)   # unknown until a field or a constraint says


def _leg():
    model = load_model(MODELS / "leg.toml")
    order = model.order()
    sensors = [model.segment(s).sensor for s in order]
    parents = [-1] + [order.index(model.parent_joint(s).parent) for s in order[1:]]
    types = [None] + [model.parent_joint(s).type for s in order[1:]]
    return model, sensors, parents, types


@pytest.mark.parametrize("mag", [False, True])
def test_chain_streams_as_its_batch_resumes_from_state_and_keeps_the_root(mag):
    model, names, parents, types = _leg()
    rec = simulate_chain(model, 20.0, RATE, movement="gait", seed=4)
    sensors = [(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None) for s in names]
    joints = [None] + [joint_params("hinge" if t == "hinge" else "ball") for t in types[1:]]
    whole = estimate_chain(sensors, parents, joints, rate_hz=RATE, frame="ENU")
    # the root is the sensor alone, bit for bit
    alone = coahrs.estimate(*sensors[0], rate_hz=RATE, frame="ENU")
    assert np.array_equal(whole.quat[:, 0], alone)
    # in blocks, through a saved state
    cp = coahrs.observer.core_params("ENU", "extended")
    g = np.ascontiguousarray(np.stack([s[0] for s in sensors], axis=1))
    a = np.ascontiguousarray(np.stack([s[1] for s in sensors], axis=1))
    m = None if not mag else np.ascontiguousarray(np.stack([s[2] for s in sensors], axis=1))
    dt = np.full(g.shape[0], 1 / RATE)
    chain = core.Chain(parents, cp, joints)
    k = 777
    q1 = chain.update_batch(g[:k], a[:k], None if m is None else m[:k], dt[:k])[0]
    saved = chain.get_state()[0]
    other = core.Chain(parents, cp, joints)
    other.set_state(saved)
    q2 = other.update_batch(g[k:], a[k:], None if m is None else m[k:], dt[k:])[0]
    assert np.array_equal(np.concatenate([q1, q2]), whole.quat)


def test_bad_samples_at_one_sensor_stay_there():
    model, names, parents, types = _leg()
    rec = simulate_chain(model, 30.0, RATE, movement="gait", seed=5,
                         sensor=sim.SensorModel(gyr_range_rps=np.deg2rad(300.0)))
    sensors = [[rec.sensors[s].gyr.copy(), rec.sensors[s].acc.copy(), None] for s in names]
    bad = 1
    sensors[bad][0][500:520] = np.nan      # NaN rows
    sensors[bad][1][800:810] = np.nan
    sensors[bad][0][1200:1210] = np.deg2rad(400.0)   # saturated
    t = np.arange(len(rec)) / RATE
    t[1500:] += 3.0                        # a gap of 3 s for all
    joints = [None] + [joint_params("hinge" if ty == "hinge" else "ball") for ty in types[1:]]
    out = estimate_chain([tuple(s) for s in sensors], parents, joints, timestamps_s=t, frame="ENU")
    assert np.all(np.isfinite(out.quat)) and np.all(np.isfinite(out.delta_rad))
    clean = estimate_chain([(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in names], parents, joints,
                           timestamps_s=t, frame="ENU")
    # the root and sensors not below the bad one do not see it
    for i, p in enumerate(parents):
        below = i == bad or (p >= 0 and parents[i] == bad)
        if not below:
            assert np.array_equal(out.quat[:, i], clean.quat[:, i]), i


def test_the_hinge_constraint_holds_the_relative_heading_where_each_sensor_alone_drifts():
    rec, joint, p, c, jp, jc = _case("hinge", seed=0, duration_s=120.0)
    ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in (p, c)]
    truth = quat_mul(quat_conj(rec.sensors[p].quat), rec.sensors[c].quat)
    after = rec.t_s >= 5.0
    err = {}
    for j in (None, "hinge"):
        q = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE, joint=j, frame="ENU")
        err[j] = np.degrees(quat_angle(quat_mul(quat_conj(truth), q)))[after]
    assert np.sqrt(np.mean(err["hinge"] ** 2)) < 2.0 and np.max(err["hinge"][-1000:]) < 3.0
    assert np.max(err[None][-1000:]) > 10.0   # alone, the headings drift apart
    off = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE, joint="hinge", variant="offline",
                                      frame="ENU", full_output=True)
    e = np.degrees(quat_angle(quat_mul(quat_conj(truth), off.quat)))[after]
    assert np.sqrt(np.mean(e ** 2)) < 2.0 and not off.offsets.mismatch[after].any()


def test_a_ball_joint_declared_a_hinge_is_flagged_within_seconds():
    model = load_model(MODELS / "leg.toml")
    j = model.joint("ankle")
    p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
    rec = simulate_chain(model, 30.0, RATE, movement="varied", seed=1)
    ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in (p, c)]
    # its axes estimated on the fly: no hinge explains the two rates, so they are never trusted
    with pytest.warns(UserWarning, match="did not determine the hinge's axes"):
        out = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE, joint="hinge", frame="ENU", full_output=True)
    assert out.offsets.mismatch.any() and rec.t_s[np.argmax(out.offsets.mismatch)] < 5.0
    assert out.offsets.mismatch[rec.t_s >= 5.0].mean() > 0.5


@pytest.mark.parametrize("mag", [False, True])
def test_the_chain_equals_its_twin(mag):
    from coahrs.observer import core_params
    from coahrs.reference_joint import ReferenceChain
    model, names, parents, types = _leg()
    rec = simulate_chain(model, 6.0, RATE, movement="gait", seed=1)
    sensors = [(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None) for s in names]
    rng = np.random.default_rng(0)
    axes = [None] + [tuple(v / np.linalg.norm(v)) for v in rng.normal(size=(len(names) - 1, 3))]
    specs = [None] + [("hinge", axes[i], axes[i], math.pi / 2) if t == "hinge" else None
                      for i, t in enumerate(types[1:], start=1)]
    joints = [None] + [joint_params(s[0], s[1], s[2]) if s else None for s in specs[1:]]
    out = estimate_chain(sensors, parents, joints, rate_hz=RATE, frame="ENU")
    ref = ReferenceChain(parents, core_params("ENU", "extended"), specs)
    for t in range(len(rec)):
        ref.update([s[0][t] for s in sensors], [s[1][t] for s in sensors],
                   None if not mag else [s[2][t] for s in sensors], 1 / RATE)
        assert np.max(np.abs(np.array(ref.quat) - out.quat[t])) <= 1e-10, t
        assert list(ref.joint_flags) == list(out.joint_flags[t]), t


def test_estimate_joints_holds_a_hinge_without_magnetometers_and_streams_the_same():
    from coahrs.body import JointsObserver, estimate_joints, session_from_recordings
    model = load_model(MODELS / "knee.toml")
    rec = simulate_chain(model, 120.0, RATE, movement="varied", seed=2,
                         sensor=sim.SensorModel(gyr_bias_rps=np.deg2rad(0.5)))
    given = {s.name: rec.mounting[s.sensor] for s in model.segments}
    from coahrs.io import Recording
    recs = {s: Recording(gyr=rec.sensors[s].gyr, acc=rec.sensors[s].acc, mag=None, t_s=rec.t_s, rate_hz=RATE)
            for s in model.sensors}
    session = session_from_recordings(recs)
    truth = rec.joint_angles_deg["knee"]
    err = {}
    for constraint in ("auto", None):
        res = estimate_joints(model, session, calibration="given", mountings=given, constraint=constraint,
                              frame="ENU")
        e = (res.angles_deg["knee"] - truth + 180) % 360 - 180
        err[constraint] = np.sqrt(np.mean(e[rec.t_s > 60] ** 2))
    assert err["auto"] < 2.0 < err[None]
    assert res.constraints == {} and res.joint_offsets == {}
    auto = estimate_joints(model, session, calibration="given", mountings=given, frame="ENU")
    assert auto.constraints["knee"] is not None and auto.mismatch_fraction()["knee"] < 0.05
    sigma = auto.joint_offsets["knee"].delta_sigma_deg
    assert np.all(np.isfinite(sigma)) and np.max(sigma[rec.t_s > 10]) < 2.0   # the chain's δ uncertainty
    obs = JointsObserver(model, auto.alignments, constraints=auto.constraints, frame="ENU")
    dt = np.diff(session.t_s, prepend=session.t_s[0] - 1 / RATE)
    streamed = np.array([obs.update({s: tuple(None if v is None else v[i] for v in session.inputs(s))
                                     for s in model.sensors}, dt_s=dt[i])["knee"] for i in range(300)])
    assert np.array_equal(streamed, auto.angles_deg["knee"][:300])


def test_a_joint_that_moves_unlike_its_declared_type_is_warned_about():
    from coahrs.body import estimate_joints, model_from_toml, session_from_recordings
    from coahrs.io import Recording
    text = (MODELS / "leg.toml").read_text().replace('type = "ball"', 'type = "hinge"\naxis = [0.0, 0.0, 1.0]')
    text = text.replace('convention = "ankle"', 'convention = "axis"')
    declared = model_from_toml(text)
    truth = load_model(MODELS / "leg.toml")
    rec = simulate_chain(truth, 30.0, RATE, movement="varied", seed=1)
    session = session_from_recordings({s: Recording(gyr=rec.sensors[s].gyr, acc=rec.sensors[s].acc, mag=None,
                                                    t_s=rec.t_s, rate_hz=RATE) for s in truth.sensors})
    given = {s.name: rec.mounting[s.sensor] for s in truth.segments}
    with pytest.warns(UserWarning, match=r"joint 'ankle' is declared hinge .* moves more freely"):
        res = estimate_joints(declared, session, calibration="given", mountings=given, frame="ENU")
    assert res.mismatch_fraction()["ankle"] > 0.5 and res.mismatch_fraction()["knee"] < 0.05


@examples(8)
@given(seed=st.integers(0, 2 ** 16), bad=st.integers(1, 2), start=st.integers(300, 1500),
       kind=st.sampled_from(["nan", "gap", "saturated", "zero_acc"]))
def test_a_fault_at_one_sensor_of_a_chain_stays_there_and_the_joint_recovers(seed, bad, start, kind):
    model, names, parents, types = _leg()
    rec = simulate_chain(model, 60.0, RATE, movement="gait", seed=seed)
    gyr = [rec.sensors[s].gyr.copy() for s in names]
    acc = [rec.sensors[s].acc.copy() for s in names]
    t = rec.t_s.copy()
    stop = start + 50
    if kind == "nan":
        gyr[bad][start:stop] = np.nan
    elif kind == "saturated":
        gyr[bad][start:stop] = np.deg2rad(2000.0)
    elif kind == "zero_acc":
        acc[bad][start:stop] = 0.0
    else:
        t[start:] += 2.0        # a gap for every sensor (one clock)
    axes = {i: (_true_axis(rec, "knee", 0, "parent"), _true_axis(rec, "knee", 0, "child"))
            for i, ty in enumerate(types) if ty == "hinge"}
    joints = [None] + [joint_params("hinge", *axes[i]) if ty == "hinge" else None
                       for i, ty in enumerate(types) if i > 0]
    out = estimate_chain([(g, a, None) for g, a in zip(gyr, acc)], parents, joints, timestamps_s=t, frame="ENU")
    assert np.all(np.isfinite(out.quat)) and np.all(np.isfinite(out.delta_rad))
    clean = estimate_chain([(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in names], parents, joints,
                           timestamps_s=t, frame="ENU")
    for i in range(len(names)):
        below = i == bad or any(p == bad for p in [parents[i]]) or (parents[i] >= 0 and parents[parents[i]] == bad)
        if not below and kind != "gap":
            assert np.array_equal(out.quat[:, i], clean.quat[:, i]), i
    k = names.index(model.segment("shank").sensor)
    p = parents[k]
    truth = quat_mul(quat_conj(rec.sensors[names[p]].quat), rec.sensors[names[k]].quat)
    late = np.arange(len(t)) >= stop + int(20 * RATE)

    def late_error(q):
        est = quat_mul(quat_conj(q[:, p]), q[:, k])
        return np.sqrt(np.mean(np.degrees(quat_angle(quat_mul(quat_conj(truth), est)))[late] ** 2))
    # 20 s after the fault the constraint holds the heading again: the relative error is the clean
    # run's, or what the two sensors' own inclination errors leave (their observers' recovery is
    # theirs, not the chain's), within 2°
    from coahrs.metrics import attitude_errors

    def inclination(i):
        e = attitude_errors(out.quat[:, i], rec.sensors[names[i]].quat)
        return np.degrees(np.sqrt(np.mean(e.inclination[late] ** 2)))
    assert late_error(out.quat) < max(late_error(clean.quat), inclination(p) + inclination(k)) + 2.0
