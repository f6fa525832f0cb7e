"""The heading-through-joints sections of bench/joint_accuracy.py ("Body segments II").

- ``heading_table``: simulator, 10 minutes at 100 Hz, MEMS noise, a gyro bias of 0.5 °/s per
  sensor (random direction): a hinge (knee) and a 2-DoF joint (elbow) without magnetometer, and the
  hinge with magnetometers and a 60-s field disturbance at the child sensor. Joint-angle RMS error
  after 5 s, and over the first and the last minute (drift), per method: coahrs with the joint's
  constraint (``relative_orientation(joint=...)``, axes estimated from the recording; online and
  offline), and each sensor alone by coahrs and by VQF (online, offline).
- ``mismatch_table``: a ball joint (ankle) declared a hinge: when the constraint's residual first
  flags it, and how often it flags a true hinge (false alarms).
- ``openaxes_constrained``: OpenAXES, 6D, the hinge constraint against each sensor alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import coahrs
from coahrs import sim
from coahrs.body import MagDisturbance, load_model, simulate_chain
from coahrs.quaternion import quat_conj, quat_mul

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
RATE_HZ = 100.0
SKIP_S = 5.0
BIAS_DPS = 0.5
#: (label, model file, movement, joint, magnetometers, disturbance at the child)
HEADING_CASES = (
    ("hinge, 6D", "knee.toml", "varied", "knee", False, False),
    ("2-DoF, 6D", "arm.toml", "varied", "elbow", False, False),
    ("hinge, 9D + 60 s disturbance", "knee.toml", "varied", "knee", True, True),
)


def _wrapped(a):
    return (a + 180.0) % 360.0 - 180.0


def _methods(estimators):
    """Name → ``f(rec, parent, child, joint_type, mag) -> q_rel``."""
    def constrained(variant):
        def f(rec, p, c, jt, mag):
            ins = [(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None) for s in (p, c)]
            return coahrs.relative_orientation(ins[0], ins[1], rate_hz=RATE_HZ, joint=jt, variant=variant,
                                               frame="ENU")
        return f

    def alone(est):
        def f(rec, p, c, jt, mag):
            q = [est(rec.sensors[s].gyr, rec.sensors[s].acc, rec.sensors[s].mag if mag else None, RATE_HZ)
                 for s in (p, c)]
            return quat_mul(quat_conj(q[0]), q[1])
        return f

    out = {"coahrs joint": constrained("extended"), "coahrs offline joint": constrained("offline")}
    out.update({f"{n} alone": alone(e) for n, e in estimators.items()})
    return out


def heading_table(estimators, duration_s=600.0, seeds=range(4)) -> None:
    methods = _methods(estimators)
    print(f"Simulator: heading through the joint; {duration_s:g} s at {RATE_HZ:g} Hz, MEMS noise, gyro bias "
          f"{BIAS_DPS:g} deg/s per sensor; joint-angle RMS error (deg) after {SKIP_S:g} s / first minute / "
          f"last minute, mean over {len(seeds)} seeds (max over seeds in brackets); axes estimated from the "
          f"recording for 'joint' methods")
    print(f"{'case':30s} {'method':22s} {'RMS':>14s} {'first min':>10s} {'last min':>10s}")
    for label, file, movement, joint, mag, disturbed in HEADING_CASES:
        model = load_model(MODELS / file)
        j = model.joint(joint)
        conv = j.angle_convention()
        p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
        rows = {n: [] for n in methods}
        for seed in seeds:
            dist = (MagDisturbance(c, (0.25, 0.15, 0.0), start_s=min(200.0, 0.3 * duration_s), duration_s=60.0,
                                   ramp_s=2.0) if disturbed else None)
            rec = simulate_chain(model, duration_s, RATE_HZ, movement=movement, seed=seed, mag_disturbance=dist,
                                 sensor=sim.SensorModel(gyr_bias_rps=np.deg2rad(BIAS_DPS)))
            truth = conv.angles(rec.joint_quat[joint])
            t = rec.t_s
            for n, f in methods.items():
                q_rel = f(rec, p, c, j.type, mag)
                q_seg = quat_mul(quat_mul(rec.mounting[p], q_rel), quat_conj(rec.mounting[c]))
                err = _wrapped(conv.angles(q_seg) - truth)
                def rms(mask):
                    return float(np.sqrt(np.mean(err[mask] ** 2)))
                first = (t >= SKIP_S) & (t < SKIP_S + 60.0)
                rows[n].append((rms(t >= SKIP_S), rms(first), rms(t >= t[-1] - 60.0)))
        for n, r in rows.items():
            r = np.asarray(r)
            print(f"{label:30s} {n:22s} {np.mean(r[:, 0]):6.2f} [{np.max(r[:, 0]):5.2f}] {np.mean(r[:, 1]):10.2f} "
                  f"{np.mean(r[:, 2]):10.2f}")
            label = ""
    print("  (targets: hinge 6D <= 1.0 deg and last minute <= first minute + 0.3; 2-DoF 6D <= 2.0; hinge 9D with "
          "the disturbance <= 1.5)")


def mismatch_table(duration_s=60.0, seeds=range(4)) -> None:
    print(f"Residual of the hinge constraint: a ball joint (leg model's ankle: varied movement about all three "
          f"axes; gait, mostly about one) declared a hinge, and a true hinge (knee); {duration_s:g} s, 6D, axes "
          f"estimated from the recording; flagged above residual_limit (4 deg)")
    print(f"{'joint':26s} {'seed':>4s} {'first flagged (s)':>18s} {'flagged after 5 s':>18s} {'median residual':>16s}")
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
            print(f"{label:26s} {seed:4d} {first:>18s} {100 * np.mean(m[after]):17.1f}% "
                  f"{np.median(out.offsets.residual_deg[after]):15.1f}°")
            label = ""


def openaxes_constrained(oa, folder, estimators) -> None:
    print(f"OpenAXES ({folder}), 6D: the hinge constraint (coahrs relative_orientation(joint='hinge'), axis "
          f"estimated from the recording) against each sensor alone; mean absolute error after {oa.SKIP_S:g} s "
          f"(deg): hinge angle about the functional axis / rotation angle of the relative orientation (README's "
          f"measure)")
    names = ["coahrs joint", "coahrs offline joint"] + [f"{n} alone" for n in estimators]
    print(f"{'scenario':14s} {'sync':6s} " + " ".join(f"{n:>20s}" for n in names))
    totals = {n: [] for n in names}
    for sc in oa.scenarios(folder):
        session = oa.read_session(folder, sc)
        ok = all(ch.ok for ch in oa.check_sync(session, folder, sc))
        truth = oa.truth_rel(folder, sc, len(session))
        rp, rc = session.recordings[oa.PARENT], session.recordings[oa.CHILD]
        axis = oa.functional_axis(rp.gyr, rc.gyr)
        cells = []
        for n in names:
            if n.startswith("coahrs") and "joint" in n:
                q = session.relative_orientation(oa.PARENT, oa.CHILD, joint="hinge",
                                                 variant="offline" if "offline" in n else "extended")
            else:
                f = estimators[n[: -len(" alone")]]
                q = quat_mul(quat_conj(f(rp.gyr, rp.acc, None, session.rate_hz)), f(rc.gyr, rc.acc, None,
                                                                                     session.rate_hz))
            e = oa.hinge_angle_errors(q, truth, rp.gyr, rc.gyr, axis=axis)
            cells.append(f"{e[0]:6.2f} / {e[1]:6.2f}")
            if ok:
                totals[n].append(e)
        print(f"{sc:14s} {'ok' if ok else 'BROKEN':6s} " + " ".join(f"{x:>20s}" for x in cells))
    print(f"{'mean (synced)':14s} {'':6s} " + " ".join(
        f"{np.mean([e[0] for e in totals[n]]):6.2f} / {np.mean([e[1] for e in totals[n]]):6.2f}".rjust(20)
        for n in names))
    print("  (target: hinge angle <= 0.8 deg; README measure, each sensor alone: VQF 1.33, offline VQF 1.20, "
          "RING as a chain 2.52)")
