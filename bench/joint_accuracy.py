"""Joint accuracy: relative orientation and joint angles of two sensors, each figure next to the
baselines of the same run (each sensor estimated alone by coahrs and by VQF).

    python bench/joint_accuracy.py [--data ../shared/data/openaxes] [--no-sim] [--no-openaxes] [--quick]

- Simulator, joint angles (:func:`coahrs.body.simulate_chain`, the models of ``examples/models/``):
  with magnetometers (the field the same at both sensors), ``joint=None`` and the sensors'
  mountings on their segments known, per joint convention (hinge, 2-DoF, ball in the ISB's
  angles) the RMS error of each joint angle, of the relative orientation of the two sensors, and
  of each sensor's own orientation: the joint angles are as good as the two orientations.
- Simulator, functional calibration over several seeds (median and max): the hinge axis in both
  sensors' axes after 20 s of varied movement (:func:`coahrs.body.hinge_axes_seel2012`; target
  ≤ 2°), the two axes of a 2-DoF joint (:func:`coahrs.body.two_dof_axes_laidig2022`, from the
  orientations estimated 6D by coahrs and, as the baseline, by VQF; target ≤ 3°) and a static pose
  (:func:`coahrs.body.static_pose_alignment`, orientations 9D by coahrs and by VQF; target ≤ 1°).
- Simulator, clock offsets of −2 s … +2 s between two sensors of a chain (varied movement, 60 s
  at 100 Hz) recovered from their angular rates (:func:`coahrs.body.estimate_clock_offset` and a
  session built with ``clock="estimate"``), error in samples (target: within one).
- OpenAXES robot recordings (bench/openaxes_data.py): each scenario read as a session of two
  sensors; the time sync of each IMU against the robot's encoders checked (the README names two
  scenarios where it failed); the relative orientation with ``joint=None`` (6D: no magnetometer)
  by coahrs (extended and offline variants, each sensor alone) and, where ``vqf`` is installed, by
  VQF and offline VQF (6D, each sensor alone); per scenario the mean absolute error after 5 s of
  the hinge angle (twist about the axis of the functional calibration,
  :func:`coahrs.body.hinge_axes_seel2012`, and about the principal direction of the relative rates,
  the bench's earlier stand-in) and of the rotation angle of the relative orientation (the
  README's measure: VQF 6D 1.33°, offline VQF 6D 1.20° over the six synchronised scenarios); and
  by RING, the two sensors as a chain, where ``--ring-python`` or ``$COAHRS_RING_PYTHON`` names the
  python of its environment (bench/ring_peer.py).

``--quick`` runs the simulator sections on short recordings and few seeds (a smoke test, not
figures).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

import coahrs
from coahrs import sim
from coahrs.body import (
    CalibrationError,
    estimate_clock_offset,
    hinge_axes_seel2012,
    load_model,
    pose_orientation,
    session_from_recordings,
    simulate_chain,
    static_pose_alignment,
    two_dof_axes_laidig2022,
)
from coahrs.io import Recording
from coahrs.metrics import attitude_errors, rmse_deg
from coahrs.quaternion import quat_angle, quat_conj, quat_mul, quat_rotate

_spec = importlib.util.spec_from_file_location("openaxes_data", Path(__file__).with_name("openaxes_data.py"))
oa = importlib.util.module_from_spec(_spec)
sys.modules["openaxes_data"] = oa  # dataclasses look their module up there
_spec.loader.exec_module(oa)

_spec = importlib.util.spec_from_file_location("joint_heading_cases", Path(__file__).with_name("joint_heading_cases.py"))
jhc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(jhc)

_spec = importlib.util.spec_from_file_location("ring_peer", Path(__file__).with_name("ring_peer.py"))
rp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rp)

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
RATE_HZ = 100.0
#: Simulator errors skip the first seconds, as the OpenAXES figures do (the estimates settle).
SKIP_S = oa.SKIP_S
#: (model file, movement, joint): a hinge, a 2-DoF joint and a ball joint in the ISB's angles.
JOINT_CASES = (("knee.toml", "varied", "knee"), ("arm.toml", "varied", "elbow"), ("leg.toml", "gait", "ankle"))


def estimators():
    """Name → ``f(gyr, acc, mag, rate_hz)``: one sensor's orientation (sensor → ENU), alone; 9D
    with ``mag``, 6D without. coahrs (extended, offline) and, where installed, VQF (online, offline)."""
    def coahrs_variant(variant):
        return lambda gyr, acc, mag, rate: coahrs.estimate(gyr, acc, mag, rate_hz=rate, frame="ENU", variant=variant)

    out = {"coahrs": coahrs_variant("extended"), "coahrs offline": coahrs_variant("offline")}
    try:
        from vqf import VQF, offlineVQF
    except ImportError:
        return out

    def c(x):
        return None if x is None else np.ascontiguousarray(x, dtype=float)

    def online(gyr, acc, mag, rate):
        res = VQF(1.0 / rate).updateBatch(c(gyr), c(acc), c(mag))
        return coahrs.from_convention(res["quat6D" if mag is None else "quat9D"], "vqf", frame="ENU")

    def offline_vqf(gyr, acc, mag, rate):
        res = offlineVQF(c(gyr), c(acc), c(mag), 1.0 / rate)
        return coahrs.from_convention(res["quat6D" if mag is None else "quat9D"], "vqf", frame="ENU")

    out["vqf"] = online
    out["offline vqf"] = offline_vqf
    return out


def _no_vqf_note(methods) -> None:
    if not any(n.endswith("vqf") for n in methods):
        print("(vqf not installed: pip install vqf for its baselines)")


def _wrapped_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _angle_between_deg(a, b) -> float:
    """Angle (deg) between two axes, either sign (a functional axis' sign is a convention)."""
    c = abs(float(a @ b)) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.rad2deg(np.arccos(min(c, 1.0))))


def joint_angles_table(duration_s=60.0, seeds=range(3)) -> None:
    """Joint angles with the mountings known, 9D, ``joint=None``: each angle's RMS error next to
    the relative orientation's and each sensor's own orientation error, per method."""
    methods = estimators()
    _no_vqf_note(methods)
    print(f"Simulator: joint angles with the mountings known, 9D (one field at both sensors), joint=None; "
          f"{duration_s:g} s at {RATE_HZ:g} Hz, RMS error (deg) after {SKIP_S:g} s, averaged over {len(seeds)} seeds")
    print(f"{'joint (convention)':24s} {'method':15s} {'parent':>7s} {'child':>7s} {'relative':>8s}  "
          f"{'joint angles':22s} {'within':>6s}")
    for file, movement, joint in JOINT_CASES:
        model = load_model(MODELS / file)
        j = model.joint(joint)
        conv = j.angle_convention()
        p, c = model.segment(j.parent).sensor, model.segment(j.child).sensor
        figures = {n: [] for n in methods}
        for seed in seeds:
            rec = simulate_chain(model, duration_s, RATE_HZ, movement=movement, seed=seed)
            truth_rel = quat_mul(quat_conj(rec.sensors[p].quat), rec.sensors[c].quat)
            truth_angles = conv.angles(rec.joint_quat[joint])
            for n, f in methods.items():
                q_p, q_c = (f(*rec.inputs(s), RATE_HZ) for s in (p, c))
                if n.startswith("coahrs"):
                    # the library's own path for two sensors (each alone, as above): the same numbers
                    q_rel = coahrs.relative_orientation(rec.inputs(p), rec.inputs(c), rate_hz=RATE_HZ, joint=None,
                                                        variant="offline" if "offline" in n else "extended")
                else:
                    q_rel = quat_mul(quat_conj(q_p), q_c)
                after = rec.t_s >= SKIP_S
                own = [rmse_deg(attitude_errors(q, rec.sensors[s].quat).total, after) for q, s in ((q_p, p), (q_c, c))]
                rel = rmse_deg(quat_angle(quat_mul(quat_conj(truth_rel), q_rel)), after)
                q_seg = quat_mul(quat_mul(rec.mounting[p], q_rel), quat_conj(rec.mounting[c]))
                err = _wrapped_deg(conv.angles(q_seg) - truth_angles)[after]
                angles = np.sqrt(np.mean(err ** 2, axis=0))
                figures[n].append((own[0], own[1], rel, angles))
        label = f"{joint} ({j.type} {j.convention})"
        for n, rows in figures.items():
            par, chi, rel = (float(np.mean([r[k] for r in rows])) for k in range(3))
            angles = np.mean([r[3] for r in rows], axis=0)
            # the claim: no joint angle is further off than the two orientations together
            within = "yes" if np.all(angles <= par + chi) else "NO"
            print(f"{label:24s} {n:15s} {par:7.2f} {chi:7.2f} {rel:8.2f}  "
                  f"{' '.join(f'{a:6.2f}' for a in angles):22s} {within:>6s}")
            label = ""
    print("  (parent, child: each sensor's own orientation error; relative: the two sensors' relative "
          "orientation; joint angles: each of the convention's angles; within: every joint angle's error "
          "at most parent + child)")


def _true_axis(rec, joint, k, segment):
    """The ``k``-th axis of ``joint``'s convention in the axes of the sensor on ``segment``
    ("parent" or "child"): the simulator's truth."""
    j = rec.model.joint(joint)
    axes, signs = j.angle_convention().factors()
    sensor = rec.model.segment(j.parent if segment == "parent" else j.child).sensor
    return quat_rotate(quat_conj(rec.mounting[sensor]), axes[k] * signs[k])


def _summary(errors) -> str:
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return f"{'—':>7s} {'—':>7s}"
    return f"{np.median(e):7.2f} {np.max(e):7.2f}"


def calibration_table(seeds=range(8), duration_s=20.0) -> None:
    """Functional calibration (hinge, 2-DoF) and a static pose on the simulator: axis or mounting
    errors, median and max over the seeds and both sensors."""
    print(f"Simulator: sensor-to-segment alignment, {len(seeds)} seeds, error (deg) median and max over "
          f"the seeds and both sensors")
    print(f"{'method':58s} {'median':>7s} {'max':>7s} {'target':>7s} {'refused':>8s}")

    knee = load_model(MODELS / "knee.toml")
    errors, refused = [], 0
    for seed in seeds:
        rec = simulate_chain(knee, duration_s, RATE_HZ, movement="varied", seed=seed)
        try:
            h = hinge_axes_seel2012(rec.inputs("thigh_imu")[0], rec.inputs("shank_imu")[0], rate_hz=RATE_HZ)
        except CalibrationError:
            refused += 1
            continue
        errors += [_angle_between_deg(h.parent_axis, _true_axis(rec, "knee", 0, "parent")),
                   _angle_between_deg(h.child_axis, _true_axis(rec, "knee", 0, "child"))]
    print(f"{f'hinge axis (Seel 2012), knee, varied {duration_s:g} s':58s} {_summary(errors)} {'2':>7s} "
          f"{refused:5d}/{len(seeds)}")

    methods = {n: f for n, f in estimators().items() if "offline" in n}
    results = {n: ([], 0) for n in methods}
    for seed in seeds:
        recs, t1, t2, _, _ = jhc.elbow_session(seed, duration_s)
        (g1, a1), (g2, a2) = ((r.gyr, r.acc) for r in recs)
        for n, f in methods.items():
            errs, fails = results[n]
            try:
                e = two_dof_axes_laidig2022(g1, g2, f(g1, a1, None, RATE_HZ), f(g2, a2, None, RATE_HZ))
            except CalibrationError:
                results[n] = (errs, fails + 1)
                continue
            errs += [_angle_between_deg(e.parent_axis, t1), _angle_between_deg(e.child_axis, t2)]
    for n, (errs, fails) in results.items():
        print(f"{f'2-DoF axes (Laidig 2022), elbow {duration_s:g} s, {n} 6D':58s} {_summary(errs)} "
              f"{'3':>7s} {fails:5d}/{len(seeds)}")

    results = {n: [] for n in methods}
    for seed in seeds:
        rng = np.random.default_rng(seed)
        mounting = rng.standard_normal(4)
        mounting /= np.linalg.norm(mounting)
        pose = ("upright", "abducted")[seed % 2]
        q_pose = pose_orientation(pose, [np.cos(seed), np.sin(seed), 0.0], frame="ENU")
        motion = sim.random_rotation(4.0, RATE_HZ, frame="ENU", seed=seed, start_quat=quat_mul(q_pose, mounting))
        r = sim.simulate(sim.with_rest(motion, before_s=6.0), seed=seed)
        for n, f in methods.items():
            a = static_pose_alignment(q_pose, f(r.gyr, r.acc, r.mag, RATE_HZ), gyr=r.gyr, acc=r.acc, rate_hz=RATE_HZ)
            results[n].append(float(np.rad2deg(quat_angle(quat_mul(quat_conj(a.mounting), mounting)))))
    for n, errs in results.items():
        print(f"{f'static pose (6 s still, then moved), {n} 9D':58s} {_summary(errs)} {'1':>7s} {0:5d}/{len(seeds)}")


def clock_offset_table(seeds=range(4), duration_s=60.0, offsets_s=(-2.0, -1.5, -0.737, 0.0, 0.5, 1.25, 2.0)) -> None:
    """Clock offsets between thigh and shank sensors recovered from the angular rates: by the
    estimator alone and by a session built with ``clock="estimate"``, error in samples."""
    knee = load_model(MODELS / "knee.toml")
    print(f"Simulator: clock offset of the shank's clock against the thigh's (varied movement, {duration_s:g} s "
          f"at {RATE_HZ:g} Hz), error in samples per seed")
    print(f"{'offset (s)':36s} " + " ".join(f"{d:+7.3f}" for d in offsets_s))
    by_estimator = np.zeros((len(seeds), len(offsets_s)))
    by_session = np.zeros_like(by_estimator)
    for i, seed in enumerate(seeds):
        rec = simulate_chain(knee, duration_s, RATE_HZ, movement="varied", seed=seed)
        t = rec.t_s
        # the shank's recording starts later and ends earlier: a clock offset and a shorter stretch
        inside = (t >= 3.0) & (t < duration_s - 3.0)
        thigh, shank = rec.sensors["thigh_imu"], rec.sensors["shank_imu"]
        for k, d in enumerate(offsets_s):
            est = estimate_clock_offset(t, thigh.gyr, t[inside] + d, shank.gyr[inside])
            by_estimator[i, k] = (est.offset_s - d) * RATE_HZ
            recordings = {
                "thigh": Recording(gyr=thigh.gyr, acc=thigh.acc, mag=thigh.mag, rate_hz=RATE_HZ, t_s=t),
                "shank": Recording(gyr=shank.gyr[inside], acc=shank.acc[inside], mag=shank.mag[inside],
                                   rate_hz=RATE_HZ, t_s=t[inside] + d),
            }
            session = session_from_recordings(recordings, clock="estimate")
            by_session[i, k] = (session.clock_offsets_s["shank"] - d) * RATE_HZ
        for name, errs in (("estimate_clock_offset", by_estimator), ('session, clock="estimate"', by_session)):
            print(f"{f'seed {seed} {name}':36s} " + " ".join(f"{e:+7.2f}" for e in errs[i]))
    worst = max(np.max(np.abs(by_estimator)), np.max(np.abs(by_session)))
    print(f"  largest error {worst:.2f} samples; within one sample: {'yes' if worst < 1 else 'NO'} (the error "
          f"follows the movement, not the offset, and is the same with noise-free sensors)")


def openaxes(folder, ring_python=None) -> None:
    methods = estimators()
    _no_vqf_note(methods)
    ring = rp.ring_python(ring_python)
    if ring is None:
        print(rp.NOT_INSTALLED)
    print(f"OpenAXES ({folder}): mean absolute error after {oa.SKIP_S:g} s, deg: hinge angle about the "
          f"functional axis of Seel 2012 / about the stand-in axis / rotation angle of the relative "
          f"orientation (README's measure)")
    names = list(methods) + (["ring"] if ring else [])
    width = 24
    print(f"{'scenario':14s} {'sync':6s} " + " ".join(f"{n:>{width}s}" for n in names))
    totals = {n: [] for n in names}
    broken = []
    for sc in oa.scenarios(folder):
        session = oa.read_session(folder, sc)
        checks = oa.check_sync(session, folder, sc)
        ok = all(c.ok for c in checks)
        truth = oa.truth_rel(folder, sc, len(session))
        gp, gc = session.recordings[oa.PARENT].gyr, session.recordings[oa.CHILD].gyr
        axes = {"seel": oa.functional_axis(gp, gc)}
        cells = []
        for n in names:
            p, c = session.recordings[oa.PARENT], session.recordings[oa.CHILD]
            if n == "ring":
                # the two sensors as a chain, the forearm its root: 6D, the hinge's constraint learnt
                q = rp.ring_relative(p.gyr, p.acc, c.gyr, c.acc, session.rate_hz, python=ring)
            elif n.startswith("coahrs"):
                q = session.relative_orientation(oa.PARENT, oa.CHILD, joint=None,
                                                 variant="offline" if "offline" in n else "extended")
            else:
                f = methods[n]
                q = quat_mul(quat_conj(f(p.gyr, p.acc, None, session.rate_hz)), f(c.gyr, c.acc, None, session.rate_hz))
            seel, rot = oa.hinge_angle_errors(q, truth, gp, gc, axis=axes["seel"])
            stand_in, _ = oa.hinge_angle_errors(q, truth, gp, gc)
            cells.append(f"{seel:6.2f} / {stand_in:6.2f} / {rot:6.2f}")
            if ok:
                totals[n].append((seel, stand_in, rot))
        print(f"{sc:14s} {'ok' if ok else 'BROKEN':6s} " + " ".join(f"{c:>{width}s}" for c in cells))
        if not ok:
            broken.append((sc, [c.text for c in checks if not c.ok]))
    print(f"{'mean (synced)':14s} {'':6s} " + " ".join(
        f"{' / '.join(f'{np.mean([r[k] for r in totals[n]]):6.2f}' for k in range(3)):>{width}s}" for n in names))
    for sc, why in broken:
        print(f"time sync broken in {sc}: {'; '.join(why)} (left out of the mean)")


def _ring_fn(path):
    """RING as ``f(gyr_p, acc_p, gyr_c, acc_c, rate_hz) -> q_rel`` where it installs, else None."""
    python = rp.ring_python(path)
    if python is None:
        return None
    return lambda gp, ap, gc, ac, rate: rp.ring_relative(gp, ap, gc, ac, rate, python=python)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", help="OpenAXES folder (default ../shared/data/openaxes)")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator sections")
    ap.add_argument("--no-openaxes", action="store_true", help="skip the OpenAXES section")
    ap.add_argument("--quick", action="store_true",
                    help="simulator sections on short recordings and one or two seeds (a smoke test)")
    ap.add_argument("--ring-python", metavar="PATH",
                    help=f"python of a venv with imt-ring, for a RING column (default ${rp.ENV_VAR}; bench/README.md)")
    args = ap.parse_args(argv)
    try:  # a wrong path told before the long run, not at the OpenAXES table
        if not args.no_openaxes:
            rp.ring_python(args.ring_python, name="--ring-python")
    except ValueError as exc:
        ap.error(str(exc))
    t0 = time.time()
    if not args.no_openaxes:
        folder = oa.data_dir(args.data)
        if folder is None:
            print(f"OpenAXES not found ({args.data or oa.DEFAULT}): skipped; see ../shared/data/openaxes/README.md")
        else:
            openaxes(folder, ring_python=args.ring_python)
            jhc.openaxes_constrained(oa, folder, estimators())
    if not args.no_sim:
        if args.quick:
            joint_angles_table(duration_s=10.0, seeds=range(1))
            # seed 2: the 2-DoF fit refuses seeds 1 and 7 of the eight (the orientations fit the joint
            # too loosely for that movement; with the accelerometer filter's τ fixed: 4, 6 and 7)
            calibration_table(seeds=range(2, 3))
            clock_offset_table(seeds=range(1), offsets_s=(-2.0, 0.0, 2.0))
            jhc.heading_table(estimators(), duration_s=30.0, seeds=range(1), ring=_ring_fn(args.ring_python))
            jhc.mismatch_table(duration_s=20.0, seeds=range(1))
        else:
            joint_angles_table()
            calibration_table()
            clock_offset_table()
            jhc.heading_table(estimators(), ring=_ring_fn(args.ring_python))
            jhc.mismatch_table()
    print(f"({time.time() - t0:.1f} s; coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
