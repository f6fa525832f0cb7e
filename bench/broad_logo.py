"""BROAD, leave one group out: are the extended variant's defaults (and a fit of them) as good on
trials they were not chosen on? Every figure next to VQF's of the same run.

    python bench/broad_logo.py [--data ../shared/data/broad] [--max-evals 120] [--workers 2]

The trials are put in three groups by their BROAD groups (``trials.json``; by the name where it has
none): *rotation* (undisturbed rotation), *translation* (undisturbed translation) and *disturbed*
(tapping, vibration, magnets). :func:`coahrs.tuning.tune` fits the extended variant's search space
(``coahrs.tuning.SEARCH_SPACES["extended"]``) to all trials (*fitted*, the score a default
chosen on these trials would show) and, ``folds="groups"``, to the trials of two groups, scoring
the third (*held-out*: what to expect of such a fit on a kind of recording it has not seen).
Printed per trial: BROAD total RMSE (deg, movement samples) of VQF (9D), the defaults, the fit on
all trials and the held-out fit; the mean; and on how many trials each beats VQF. The issue-17
targets: the defaults' mean <= 1.87 deg and beating VQF on 8 of the 10, chosen by the held-out
figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from broad_data import add_data_argument, trial_files, trials_json  # noqa: E402

import coahrs  # noqa: E402
from coahrs import tuning  # noqa: E402
from coahrs.io import read_broad  # noqa: E402
from coahrs.metrics import error_summary  # noqa: E402

GROUPS = ("rotation", "translation", "disturbed")


def group_of(name: str, listed: dict) -> str:
    """A trial's group: BROAD's own where ``trials.json`` lists the trial, else from its name."""
    tags = set(listed.get(name, {}).get("groups", ())) or set(name.split("_"))
    if "disturbed" in tags:
        return "disturbed"
    return "translation" if "translation" in tags else "rotation"


def vqf_total(rec) -> float:
    from vqf import VQF

    q = coahrs.from_convention(VQF(1.0 / rec.rate_hz).updateBatch(rec.gyr, rec.acc, rec.mag)["quat9D"], "vqf",
                               frame="ENU")
    return error_summary(q, rec.reference, rec.mask).total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_data_argument(ap)
    ap.add_argument("--max-evals", type=int, default=120, help="parameter sets per fit (default %(default)s)")
    ap.add_argument("--workers", type=int, default=2, help="processes scoring trials (default %(default)s)")
    args = ap.parse_args(argv)
    t0 = time.time()
    files = trial_files(args.data)
    if not files:
        raise SystemExit(f"--data {args.data}: no BROAD .hdf5 files")
    listed_path = trials_json(args.data)
    listed = json.loads(listed_path.read_text())["trials"] if listed_path else {}
    names = [f.stem for f in files]
    groups = [group_of(n, listed) for n in names]
    try:
        vqf = [vqf_total(read_broad(f)) for f in files]
    except ImportError:
        print("vqf not installed (pip install vqf): its column is left out", file=sys.stderr)
        vqf = [float("nan")] * len(files)
    res = tuning.tune([str(f) for f in files], variant="extended", folds="groups", groups=groups,
                      max_evals=args.max_evals, workers=args.workers)
    cols = {"VQF": vqf, "defaults": res.baseline_per_recording, "fitted (all)": res.per_recording,
            "held-out": res.held_out}
    print(f"BROAD total RMSE (deg, movement samples), extended variant; fits of its search space "
          f"({', '.join(res.space)}), {args.max_evals} parameter sets each; held-out: fitted on the other groups")
    print(f"{'trial':44s} {'group':12s} " + " ".join(f"{c:>13s}" for c in cols))
    for i, (n, g) in enumerate(zip(names, groups)):
        print(f"{n:44s} {g:12s} " + " ".join(f"{cols[c][i]:13.2f}" for c in cols))
    print(f"{'mean':57s} " + " ".join(f"{np.mean(cols[c]):13.2f}" for c in cols))
    for g in GROUPS:
        idx = [i for i, x in enumerate(groups) if x == g]
        if idx:
            print(f"{'  mean ' + g:57s} " + " ".join(f"{np.mean([cols[c][i] for i in idx]):13.2f}" for c in cols))
    wins = {c: int(np.sum(np.asarray(cols[c]) < np.asarray(vqf))) for c in cols if c != "VQF"}
    print(f"{'trials better than VQF':57s} {'':13s} " + " ".join(f"{wins[c]:>10d}/{len(files)}" for c in wins))
    def fmt(p):
        return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items())

    for g, p in zip(dict.fromkeys(groups), res.fold_params):
        print(f"  held-out fit without {g}: {fmt(p)}")
    print(f"  fit on all trials: {fmt(res.params)}")
    print(f"  (targets: defaults' mean <= 1.87 and better than VQF on >= 8 of 10; {time.time() - t0:.0f} s; "
          f"coahrs {coahrs.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
