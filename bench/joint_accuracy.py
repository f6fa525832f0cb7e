"""Joint accuracy: relative orientation of two sensors, each figure next to the baselines of the same run.

    python bench/joint_accuracy.py [--data ../shared/data/openaxes] [--no-sim]

- OpenAXES robot recordings (bench/openaxes_data.py): each scenario read as a session of two
  sensors; the time sync of each IMU against the robot's encoders checked (the README names two
  scenarios where it failed); the relative orientation with ``joint=None`` (6D: no magnetometer)
  by coahrs (extended and offline variants, each sensor alone) and, where ``vqf`` is installed, by
  VQF and offline VQF (6D, each sensor alone); per scenario the mean absolute error after 5 s of
  the hinge angle (twist about the functionally estimated axis) and of the rotation angle of the
  relative orientation (the README's measure: VQF 6D 1.33°, offline VQF 6D 1.20° over the six
  synchronised scenarios).
- Simulator: clock offsets between two sensors of a chain (varied movement, 60 s at 100 Hz)
  recovered from their angular rates, error in samples.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

import coahrs
from coahrs.quaternion import quat_conj, quat_mul

_spec = importlib.util.spec_from_file_location("openaxes_data", Path(__file__).with_name("openaxes_data.py"))
oa = importlib.util.module_from_spec(_spec)
sys.modules["openaxes_data"] = oa  # dataclasses look their module up there
_spec.loader.exec_module(oa)


def _vqf_methods():
    try:
        from vqf import VQF, offlineVQF
    except ImportError:
        return {}

    def online(gyr, acc, rate):
        return VQF(1.0 / rate).updateBatch(np.ascontiguousarray(gyr), np.ascontiguousarray(acc))["quat6D"]

    def offline(gyr, acc, rate):
        return offlineVQF(np.ascontiguousarray(gyr), np.ascontiguousarray(acc), None, 1.0 / rate)["quat6D"]

    return {"vqf 6D": online, "offline vqf 6D": offline}


def openaxes(folder) -> None:
    methods = {
        "coahrs 6D": lambda s: s.relative_orientation(oa.PARENT, oa.CHILD, joint=None, variant="extended"),
        "coahrs offline 6D": lambda s: s.relative_orientation(oa.PARENT, oa.CHILD, joint=None, variant="offline"),
    }
    def each_alone(f):
        def relative(s):
            p, c = s.recordings[oa.PARENT], s.recordings[oa.CHILD]
            return quat_mul(quat_conj(f(p.gyr, p.acc, s.rate_hz)), f(c.gyr, c.acc, s.rate_hz))
        return relative

    for name, f in _vqf_methods().items():
        methods[name] = each_alone(f)
    if len(methods) == 2:
        print("(vqf not installed: pip install vqf for its baselines)")
    print(f"OpenAXES ({folder}): mean absolute error after {oa.SKIP_S:g} s, deg: hinge angle (functional axis) / "
          f"rotation angle of the relative orientation (README's measure)")
    names = list(methods)
    print(f"{'scenario':14s} {'sync':5s} " + " ".join(f"{n:>18s}" for n in names))
    totals = {n: [] for n in names}
    broken = []
    for sc in oa.scenarios(folder):
        session = oa.read_session(folder, sc)
        checks = oa.check_sync(session, folder, sc)
        ok = all(c.ok for c in checks)
        truth = oa.truth_rel(folder, sc, len(session))
        cells = []
        for n, f in methods.items():
            q = f(session)
            h, r = oa.hinge_angle_errors(q, truth, session.recordings[oa.PARENT].gyr, session.recordings[oa.CHILD].gyr)
            cells.append(f"{h:8.2f} / {r:7.2f}")
            if ok:
                totals[n].append((h, r))
        print(f"{sc:14s} {'ok' if ok else 'BROKEN':5s} " + " ".join(f"{c:>18s}" for c in cells))
        if not ok:
            broken.append((sc, [c.text for c in checks if not c.ok]))
    print(f"{'mean (synced)':14s} {'':5s} " + " ".join(
        f"{np.mean([h for h, _ in totals[n]]):8.2f} / {np.mean([r for _, r in totals[n]]):7.2f}" for n in names))
    for sc, why in broken:
        print(f"time sync broken in {sc}: {'; '.join(why)} (left out of the mean)")


def clock_offsets() -> None:
    from coahrs.body import estimate_clock_offset, load_model, simulate_chain

    model = load_model(Path(__file__).resolve().parents[1] / "examples" / "models" / "knee.toml")
    print("Simulator: clock offset between thigh and shank sensors (varied movement, 60 s at 100 Hz), error in samples")
    for seed in range(4):
        rec = simulate_chain(model, 60.0, 100.0, movement="varied", seed=seed)
        t = rec.t_s
        inside = (t >= 3.0) & (t < 57.0)
        errs = []
        for d in (-2.0, -0.737, 0.0, 1.25, 2.0):
            est = estimate_clock_offset(t, rec.sensors["thigh_imu"].gyr,
                                        t[inside] + d, rec.sensors["shank_imu"].gyr[inside])
            errs.append((est.offset_s - d) * rec.rate_hz)
        print(f"  seed {seed}: " + " ".join(f"{e:+.2f}" for e in errs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", help="OpenAXES folder (default ../shared/data/openaxes)")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator section")
    args = ap.parse_args(argv)
    t0 = time.time()
    folder = oa.data_dir(args.data)
    if folder is None:
        print(f"OpenAXES not found ({args.data or oa.DEFAULT}): skipped; see ../shared/data/openaxes/README.md")
    else:
        openaxes(folder)
    if not args.no_sim:
        clock_offsets()
    print(f"({time.time() - t0:.1f} s; coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
