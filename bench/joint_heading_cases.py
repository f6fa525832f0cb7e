"""The heading-through-joints sections of bench/joint_accuracy.py ("Body segments II").

- ``heading_table``: simulator, 10 minutes at 100 Hz, MEMS noise, a gyro bias of 0.5 °/s per
  sensor (random direction): a hinge (knee) and a 2-DoF joint (elbow) without magnetometer, and the
  hinge with magnetometers and a 60-s field disturbance at the child sensor. Joint-angle RMS error
  after 5 s, and over the first and the last minute (drift), per method: coahrs with the joint's
  constraint (``relative_orientation(joint=...)``; online, the axes on the fly from the samples so
  far, and offline, the axes from the whole recording), and each sensor alone by coahrs and by VQF
  (online, offline).
- ``mismatch_table``: a ball joint (ankle) declared a hinge: when the constraint's residual first
  flags it, and how often it flags a true hinge (false alarms).
- ``openaxes_constrained``: OpenAXES, 6D, the hinge constraint against each sensor alone.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

import coahrs
from coahrs import sim
from coahrs.body import MagDisturbance, load_model, simulate_chain
from coahrs.quaternion import quat_conj, quat_mul, quat_rotate

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
RATE_HZ = 100.0
SKIP_S = 5.0
BIAS_DPS = 0.5
ELBOW = load_model(MODELS / "arm.toml").joint("elbow").angle_convention()


def _wrapped(a):
    return (a + 180.0) % 360.0 - 180.0


def elbow_session(seed, duration_s, sensor=None):
    """An elbow (the arm model's 2-DoF joint, flexion about Z then pronation about Y) moved about
    both axes independently and widely (flexion 60° ± 55°, pronation ± 70°: sums of two sines),
    its upper arm turning freely: the simulator's reaching moves the two angles in lockstep and
    its varied movement pronates by 10° only, neither enough to tell the axes apart. Each sensor
    at a random mounting with MEMS noise and bias (``sensor``: a coahrs.sim.SensorModel), no lever
    arm. Returns the two recordings, the true axes in the sensors' axes, the two mountings and the
    true angles (deg)."""
    rng = np.random.default_rng(seed)
    upper = sim.random_rotation(duration_s, RATE_HZ, frame="ENU", seed=seed, max_rate_dps=60.0)
    t = upper.t_s
    f1, f2 = rng.uniform(0.2, 0.5, 2), rng.uniform(0.2, 0.6, 2)
    flexion = 60 + 40 * np.sin(2 * np.pi * f1[0] * t + 1) + 15 * np.sin(2 * np.pi * f1[1] * t)
    pronation = 50 * np.sin(2 * np.pi * f2[0] * t + 2) + 20 * np.sin(2 * np.pi * f2[1] * t + 0.5)
    angles = np.column_stack([flexion, pronation])
    fore = quat_mul(upper.quat, ELBOW.rotation(angles))
    mountings = rng.standard_normal((2, 4))
    mountings /= np.linalg.norm(mountings, axis=1, keepdims=True)
    zero = np.zeros((t.shape[0], 3))
    kw = {} if sensor is None else {"sensor": sensor}
    recs = [sim.simulate(sim.trajectory_from_attitude(t, quat_mul(q, m), zero, zero, RATE_HZ, "ENU"),
                         seed=seed + 1000 * k, **kw) for k, (q, m) in enumerate(zip((upper.quat, fore), mountings))]
    axes, signs = ELBOW.factors()
    j1 = quat_rotate(quat_conj(mountings[0]), axes[0] * signs[0])
    j2 = quat_rotate(quat_conj(mountings[1]), axes[1] * signs[1])
    return recs, j1, j2, mountings, angles


def _model_case(file, movement, joint, mag, disturbed):
    def make(seed, duration_s, sensor):
        model = load_model(MODELS / file)
        j = model.joint(joint)
        p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
        dist = (MagDisturbance(c, (0.25, 0.15, 0.0), start_s=min(200.0, 0.3 * duration_s), duration_s=60.0,
                               ramp_s=2.0) if disturbed else None)
        rec = simulate_chain(model, duration_s, RATE_HZ, movement=movement, seed=seed, mag_disturbance=dist,
                             sensor=sensor)
        ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None) for s in (p, c)]
        axes, signs = j.angle_convention().factors()
        a1 = axes[0] * signs[0] if j.type == "hinge" else axes[1] * signs[1]
        true_axes = (quat_rotate(quat_conj(rec.mounting[p]), axes[0] * signs[0]),
                     quat_rotate(quat_conj(rec.mounting[c]), a1))
        return (ins, j.type, j.angle_convention(), (rec.mounting[p], rec.mounting[c]), rec.joint_angles_deg[joint],
                true_axes)
    return make


def _elbow_case(seed, duration_s, sensor):
    recs, j1, j2, m, angles = elbow_session(seed, duration_s, sensor)
    return [(r.gyr, r.acc, None) for r in recs], "2dof", ELBOW, (m[0], m[1]), angles, (j1, j2)


#: (label, case builder, axes given): axes estimated unless given (the truth).
HEADING_CASES = (
    ("hinge, 6D", _model_case("knee.toml", "varied", "knee", False, False), False),
    ("2-DoF, 6D (elbow, both axes)", _elbow_case, False),
    ("2-DoF, 6D (arm, axes given)", _model_case("arm.toml", "varied", "elbow", False, False), True),
    ("hinge, 9D + 60 s disturbance", _model_case("knee.toml", "varied", "knee", True, True), False),
)


#: RING is slow on CPU (about 3 s per 10 s of two sensors here): it runs on the first RING_S
#: seconds of each seed of the 6D cases, and its row says so.
RING_S = 120.0


def heading_table(estimators, duration_s=600.0, seeds=range(4), ring=None) -> None:
    """``ring``: ``f(gyr_p, acc_p, gyr_c, acc_c, rate_hz) -> q_rel`` (bench/ring_peer.py), or None."""
    names = ["coahrs joint", "coahrs offline joint"] + [f"{n} alone" for n in estimators]
    print(f"Simulator: heading through the joint; {duration_s:g} s at {RATE_HZ:g} Hz, MEMS noise, gyro bias "
          f"{BIAS_DPS:g} deg/s per sensor; joint-angle RMS error (deg) after {SKIP_S:g} s (mean of the angles; "
          f"max over seeds in brackets) / first minute / last minute, mean over {len(seeds)} seeds; 'joint' "
          f"methods: coahrs.relative_orientation(joint=...), axes estimated unless given (causal: on the fly from the "
          f"samples so far, a hinge's from the gyroscopes, a 2-DoF joint's fitted on the last 30 s; offline: from the "
          f"whole recording)")
    print(f"{'case':30s} {'method':22s} {'RMS':>14s} {'first min':>10s} {'last min':>10s}")
    sensor = sim.SensorModel(gyr_bias_rps=np.deg2rad(BIAS_DPS))
    for label, make, given in HEADING_CASES:
        rows = {n: [] for n in names}
        for seed in seeds:
            ins, jtype, conv, (mp, mc), truth, true_axes = make(seed, duration_s, sensor)
            t = np.arange(ins[0][0].shape[0]) / RATE_HZ
            if ring is not None and all(x[2] is None for x in ins):   # RING is 6D only
                rows.setdefault("ring", [])
                k = int(min(RING_S, duration_s) * RATE_HZ)
                q_rel = ring(ins[0][0][:k], ins[0][1][:k], ins[1][0][:k], ins[1][1][:k], RATE_HZ)
                err = _wrapped(conv.angles(quat_mul(quat_mul(mp, q_rel), quat_conj(mc))) - truth[:k])
                after = t[:k] >= SKIP_S
                rms = float(np.mean(np.sqrt(np.mean(err[after] ** 2, axis=0))))
                rows["ring"].append((rms, float("nan"), float("nan")))
            for n in names:
                if n.endswith("joint"):
                    q_rel = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE_HZ, joint=jtype, frame="ENU",
                                                        variant="offline" if "offline" in n else "extended",
                                                        axes=true_axes if given else None)
                else:
                    f = estimators[n[: -len(" alone")]]
                    q = [f(*x, RATE_HZ) for x in ins]
                    q_rel = quat_mul(quat_conj(q[0]), q[1])
                q_seg = quat_mul(quat_mul(mp, q_rel), quat_conj(mc))
                err = _wrapped(conv.angles(q_seg) - truth)

                def rms(mask):
                    return float(np.mean(np.sqrt(np.mean(err[mask] ** 2, axis=0))))
                first = (t >= SKIP_S) & (t < SKIP_S + 60.0)
                rows[n].append((rms(t >= SKIP_S), rms(first), rms(t >= t[-1] - 60.0)))
        for n, r in rows.items():
            r = np.asarray(r)
            shown = f"ring (first {min(RING_S, duration_s):g} s)" if n == "ring" else n
            tail = (f"{'':>10s} {'':>10s}" if n == "ring" else f"{np.mean(r[:, 1]):10.2f} {np.mean(r[:, 2]):10.2f}")
            print(f"{label:30s} {shown:22s} {np.mean(r[:, 0]):6.2f} [{np.max(r[:, 0]):5.2f}] {tail}")
            label = ""
    print("  (targets: hinge 6D <= 1.0 deg and last minute <= first minute + 0.3; 2-DoF 6D <= 2.0; hinge 9D with "
          "the disturbance <= 1.5)")


def mismatch_table(duration_s=60.0, seeds=range(4)) -> None:
    print(f"Residual of the hinge constraint: a ball joint (leg model's ankle: varied movement about all three "
          f"axes; gait, mostly about one) declared a hinge, and a true hinge (knee); {duration_s:g} s, 6D, axes "
          f"estimated on the fly (flagged where their fit leaves the rates unexplained, or the constraint's "
          f"residual is above residual_limit, 4 deg); axes in use: the share of samples with trusted axes")
    print(f"{'joint':26s} {'seed':>4s} {'first flagged (s)':>18s} {'flagged after 5 s':>18s} {'median residual':>16s} "
          f"{'axes in use':>12s}")
    for label, file, movement, joint in (("ankle (ball) as hinge", "leg.toml", "varied", "ankle"),
                                         ("ankle in gait as hinge", "leg.toml", "gait", "ankle"),
                                         ("knee (hinge) as hinge", "knee.toml", "varied", "knee")):
        model = load_model(MODELS / file)
        j = model.joint(joint)
        p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
        for seed in seeds:
            rec = simulate_chain(model, duration_s, RATE_HZ, movement=movement, seed=seed)
            ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, None) for s in (p, c)]
            out = coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE_HZ, joint="hinge", full_output=True,
                                              frame="ENU")
            m = out.offsets.mismatch
            first = f"{rec.t_s[np.argmax(m)]:.1f}" if m.any() else "never"
            after = rec.t_s >= SKIP_S
            used = np.mean((out.offsets.flags[after] & coahrs.joint_heading.FLAG_AXES_ESTIMATED) != 0)
            print(f"{label:26s} {seed:4d} {first:>18s} {100 * np.mean(m[after]):17.1f}% "
                  f"{np.median(out.offsets.residual_deg[after]):15.1f}° {100 * used:11.1f}%")
            label = ""


def openaxes_constrained(oa, folder, estimators) -> None:
    print(f"OpenAXES ({folder}), 6D: the hinge constraint (coahrs relative_orientation(joint='hinge'), axes "
          f"estimated on the fly; offline: from the recording) against each sensor alone; mean absolute error after {oa.SKIP_S:g} s "
          f"(deg): hinge angle about the functional axis / rotation angle of the relative orientation (README's "
          f"measure)")
    names = ["coahrs joint", "coahrs offline joint"] + [f"{n} alone" for n in estimators]
    print(f"{'scenario':14s} {'sync':6s} " + " ".join(f"{n:>20s}" for n in names) + f" {'axes in use':>12s}")
    totals = {n: [] for n in names}
    for sc in oa.scenarios(folder):
        session = oa.read_session(folder, sc)
        ok = all(ch.ok for ch in oa.check_sync(session, folder, sc))
        truth = oa.truth_rel(folder, sc, len(session))
        rp, rc = session.recordings[oa.PARENT], session.recordings[oa.CHILD]
        axis = oa.functional_axis(rp.gyr, rc.gyr)
        cells, used = [], ""
        for n in names:
            if n.startswith("coahrs") and "joint" in n:
                with warnings.catch_warnings():
                    # the share of samples with trusted axes is shown instead of the warning
                    warnings.filterwarnings("ignore", message=".*did not determine the hinge's axes")
                    out = session.relative_orientation(oa.PARENT, oa.CHILD, joint="hinge", full_output=True,
                                                       variant="offline" if "offline" in n else "extended")
                q = out.quat
                if "offline" not in n:
                    share = np.mean((out.offsets.flags & coahrs.joint_heading.FLAG_AXES_ESTIMATED) != 0)
                    used = f"{100 * share:11.0f}%"
            else:
                f = estimators[n[: -len(" alone")]]
                q = quat_mul(quat_conj(f(rp.gyr, rp.acc, None, session.rate_hz)), f(rc.gyr, rc.acc, None,
                                                                                     session.rate_hz))
            e = oa.hinge_angle_errors(q, truth, rp.gyr, rc.gyr, axis=axis)
            cells.append(f"{e[0]:6.2f} / {e[1]:6.2f}")
            if ok:
                totals[n].append(e)
        print(f"{sc:14s} {'ok' if ok else 'BROKEN':6s} " + " ".join(f"{x:>20s}" for x in cells) + f" {used}")
    print(f"{'mean (synced)':14s} {'':6s} " + " ".join(
        f"{np.mean([e[0] for e in totals[n]]):6.2f} / {np.mean([e[1] for e in totals[n]]):6.2f}".rjust(20)
        for n in names))
    print("  (target: hinge angle <= 0.8 deg; README measure, each sensor alone: VQF 1.33, offline VQF 1.20, "
          "RING as a chain 2.52; axes in use: the causal joint's samples with trusted on-the-fly axes)")
