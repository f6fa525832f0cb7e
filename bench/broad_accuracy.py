#!/usr/bin/env python3
"""Accuracy on the BROAD trials: coahrs against vqf and imufusion, in one run, same data.

    python bench/broad_accuracy.py [--data ../shared/data/broad] [--json out.json] [--ablation]

For every trial (HDF5 file) and method it prints the BROAD errors — total, heading and
inclination RMSE in degrees over the ``movement`` samples, with the error quaternion taken in the
earth frame, ``e = q_est ⊗ q_ref*`` (Laidig et al., Data 6(7):72, 2021) — then each method's mean
over the trials. Every method runs with its default settings as installed from PyPI; coahrs with
its default parameters in each variant. vqf and imufusion are benchmark-only dependencies
(``pip install .[bench]``); a method whose package is missing is reported as skipped.

Methods: coahrs ``paper``, ``extended`` and ``offline`` (9D), coahrs 6D (``extended`` without
magnetometer), VQF 9D (``VQF.updateBatch``), offline VQF (``offlineVQF``, its ``quat9D``),
VQF 6D (``VQF.updateBatch`` without magnetometer, its ``quat6D``) and imufusion. A 6D filter
has no heading reference, so for the 6D methods only the inclination is reported; their total
and heading are printed as ``-`` (``null`` in the JSON).

Layout (fits a 100-column terminal): one block per metric (total, heading, inclination) with
the methods as rows and the trials as columns — each trial labelled by its number prefix (a
legend follows the tables) — and the mean over all trials as the last column. The group means
follow in the same layout, with the groups as columns.

Groups: a trial belongs to a group when ``trials.json`` (in the data folder) lists one of the
group's BROAD group names for it; a trial that ``trials.json`` does not list (or a folder without
``trials.json``) is placed by its file name instead:

    undisturbed        BROAD group "undisturbed"                     name contains "undisturbed"
    translation        BROAD group "translation"                     name contains "translation"
    tapping/vibration  BROAD groups "tapping", "vibration"           name contains "tapping"/"vibration"
    magnetic           BROAD groups "stationary_magnet",             name contains "magnet"
                       "attached_magnet"

The groups overlap (the translation trials are undisturbed trials too); a group's mean is the mean
of its trials' RMSEs, as for the overall mean.

Then the margins the project must show, each with PASS/FAIL: coahrs extended mean total below
VQF 9D's, coahrs offline mean total below offline VQF's, coahrs 6D mean inclination below VQF 6D's,
and coahrs paper mode's mean total at most 5.0 deg.

``--ablation`` also runs coahrs extended with each extension switched off in turn (``ABLATIONS``,
editable) on all trials and prints each one's group means next to the default's. ``--json`` writes
everything: per-trial results, means, group means and membership, margins and the ablation.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # broad_data.py, also when loaded by path
from broad_data import add_data_argument, trial_files, trials_json  # noqa: E402

import coahrs
from coahrs.io import read_broad
from coahrs.metrics import error_summary

GRAVITY = 9.80665
METRICS = ("total", "heading", "inclination")


def run_coahrs(rec, variant="paper", use_mag=True, **params):
    mag = rec.mag if use_mag else None
    return coahrs.estimate(rec.gyr, rec.acc, mag, rate_hz=rec.rate_hz, frame="ENU", variant=variant, **params)


def run_coahrs_paper(rec):
    return run_coahrs(rec, "paper")


def run_coahrs_extended(rec):
    return run_coahrs(rec, "extended")


def run_coahrs_offline(rec):
    return run_coahrs(rec, "offline")


def run_coahrs_6d(rec):
    return run_coahrs(rec, "extended", use_mag=False)


def run_vqf(rec):
    from vqf import VQF

    out = VQF(1.0 / rec.rate_hz).updateBatch(rec.gyr, rec.acc, rec.mag)
    return coahrs.from_convention(out["quat9D"], "vqf", frame="ENU")


def run_offline_vqf(rec):
    from vqf import offlineVQF

    c = np.ascontiguousarray
    out = offlineVQF(c(rec.gyr, dtype=float), c(rec.acc, dtype=float), c(rec.mag, dtype=float), 1.0 / rec.rate_hz)
    return coahrs.from_convention(out["quat9D"], "vqf", frame="ENU")


def run_vqf_6d(rec):
    from vqf import VQF

    out = VQF(1.0 / rec.rate_hz).updateBatch(rec.gyr, rec.acc)
    return coahrs.from_convention(out["quat6D"], "vqf", frame="ENU")


def run_imufusion(rec):
    import imufusion

    # Default settings (NWU convention, gain 0.5, rejection on); only the sampling rate is the
    # recording's. imufusion 1.3 takes it from the settings and wants deg/s and g.
    settings = imufusion.AhrsSettings()
    settings.sample_rate = rec.rate_hz
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(settings)
    gyr_dps = np.degrees(rec.gyr)
    acc_g = rec.acc / GRAVITY
    out = np.empty((len(rec), 4))
    for i in range(len(rec)):
        ahrs.update(gyr_dps[i], acc_g[i], rec.mag[i])
        out[i] = ahrs.get_quaternion()
    return coahrs.from_convention(out, "imufusion-nwu", frame="ENU")


# name: (function, python package it needs or None). Order = row order of the tables.
METHODS = {
    "coahrs paper": (run_coahrs_paper, None),
    "coahrs extended": (run_coahrs_extended, None),
    "coahrs offline": (run_coahrs_offline, None),
    "coahrs 6D": (run_coahrs_6d, None),
    "vqf (VQF 9D)": (run_vqf, "vqf"),
    "offline VQF": (run_offline_vqf, "vqf"),
    "VQF 6D": (run_vqf_6d, "vqf"),
    "imufusion": (run_imufusion, "imufusion"),
}
# Methods without magnetometer: their heading (and so total) error is not meaningful.
SIX_D = frozenset({"coahrs 6D", "VQF 6D"})

# Ablation of coahrs extended: each entry switches one extension off (or the rejection on).
ABLATIONS = {
    "no acc filter": dict(acc_filter_tau_s=0.0),
    # The defaults' gains are tuned for the filtered accelerometer; the raw one needs its own (the
    # in-motion bias integral follows every linear acceleration, so it is off too).
    "raw acc, own gains": dict(acc_filter_tau_s=0.0, k_lin_incl=0.1, k_sat_incl=0.005, bias_in_motion=False),
    "raw acc, own gains, rejection": dict(acc_filter_tau_s=0.0, k_lin_incl=0.1, k_sat_incl=0.005,
                                          bias_in_motion=False, acc_rejection=True),
    "acc rejection on": dict(acc_rejection=True),
    "no rest bias": dict(bias_at_rest=False),
    "no motion bias": dict(bias_in_motion=False),
    "no mag rejection": dict(mag_rejection=False),
    "hard-iron tracking on": dict(mag_hard_iron_tracking=True),
}

# group: (BROAD group names in trials.json, file-name substrings used when trials.json lacks the trial)
GROUPS = {
    "undisturbed": (("undisturbed",), ("undisturbed",)),
    "translation": (("translation",), ("translation",)),
    "tapping/vibration": (("tapping", "vibration"), ("tapping", "vibration")),
    "magnetic": (("stationary_magnet", "attached_magnet"), ("magnet",)),
}

# The margins the project must show: (label, ours, theirs, metric).
MARGINS = (
    ("coahrs extended < VQF 9D, mean total", "coahrs extended", "vqf (VQF 9D)", "total"),
    ("coahrs offline < offline VQF, mean total", "coahrs offline", "offline VQF", "total"),
    ("coahrs 6D < VQF 6D, mean inclination", "coahrs 6D", "VQF 6D", "inclination"),
)
PAPER_TARGET = 5.0


def available(module):
    if module is None:
        return True
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def evaluate(data_dir: Path, methods=None, table=None, recordings=None):
    """``{method: {trial: {"total", "heading", "inclination", "seconds"}}}`` over the trials in ``data_dir``.

    ``methods`` restricts the run to those names of ``table`` (default :data:`METHODS`, ``{name:
    (function, package)}``). For the 6D methods (:data:`SIX_D`) total and heading are ``None``.
    ``recordings`` (``{file: Recording}``) may carry the files already read, to read them once.
    """
    table = METHODS if table is None else table
    files = trial_files(data_dir)
    if not files:
        raise SystemExit(f"no BROAD .hdf5 files in {data_dir}")
    if recordings is None:
        recordings = {}
    results = {}
    for name, (fn, module) in table.items():
        if methods is not None and name not in methods:
            continue
        if not available(module):
            print(f"[skipped] {name}: python package {module!r} is not installed (pip install .[bench])",
                  file=sys.stderr)
            continue
        results[name] = {}
        for f in files:
            if f not in recordings:
                recordings[f] = read_broad(f)
            rec = recordings[f]
            t0 = time.perf_counter()
            q = fn(rec)
            seconds = time.perf_counter() - t0
            s = error_summary(q, rec.reference, rec.mask).as_dict()
            if name in SIX_D:
                s["total"] = s["heading"] = None
            s["seconds"] = seconds
            results[name][rec.name] = s
    return results


def mean_of(per_trial: dict) -> dict:
    """Mean of each metric over the trials (``None`` where a metric is not reported, 6D heading)."""
    out = {}
    for k in METRICS:
        vals = [s[k] for s in per_trial.values()]
        out[k] = None if not vals or any(v is None for v in vals) else float(np.mean(vals))
    return out


def group_members(data_dir: Path, trials) -> dict:
    """``{group: [trial, ...]}`` from ``trials.json`` where it lists the trial, the trial name otherwise."""
    listed = {}
    path = trials_json(data_dir)
    if path is not None:
        listed = json.loads(path.read_text()).get("trials", {})
    members = {g: [] for g in GROUPS}
    for t in trials:
        for g, (broad_groups, substrings) in GROUPS.items():
            if t in listed:
                hit = any(b in listed[t].get("groups", ()) for b in broad_groups)
            else:
                hit = any(s in t for s in substrings)
            if hit:
                members[g].append(t)
    return members


def group_means(per_trial: dict, members: dict) -> dict:
    """``{group: mean_of(trials of the group)}`` (``None`` metrics for an empty group)."""
    out = {}
    for g, trials in members.items():
        sub = {t: per_trial[t] for t in trials if t in per_trial}
        out[g] = mean_of(sub) if sub else {k: None for k in METRICS}
    return out


def group_rows(results: dict, members: dict) -> dict:
    """``{method: {group: means, "all": means}}``: the rows of a group-means table."""
    return {n: {**group_means(per, members), "all": mean_of(per)} for n, per in results.items()}


def short_labels(trials) -> dict:
    """Column label per trial: its number prefix (``02``), else its first characters."""
    labels = {}
    for t in trials:
        head = t.split("_")[0]
        lab = head if head.isdigit() else t[:6]
        while lab in labels.values():
            lab = lab + "'"
        labels[t] = lab
    return labels


def _cell(v, width):
    return f"{'-':>{width}}" if v is None else f"{v:>{width}.2f}"


def print_blocks(title, rows, columns, width=7, first="method"):
    """One block per metric: ``rows`` is ``{row name: {column label: {metric: value}}}``."""
    namew = max([len(r) for r in rows] + [len(first)]) + 2
    colw = [max(width, len(c) + 2) for c in columns]
    print(title)
    for k in METRICS:
        print(f"\n{k} RMSE (deg)")
        print(first.ljust(namew) + "".join(f"{c:>{w}}" for c, w in zip(columns, colw)))
        for r, cells in rows.items():
            print(r.ljust(namew) + "".join(_cell(cells.get(c, {}).get(k), w) for c, w in zip(columns, colw)))


def _wrapped(prefix, items, sep="; "):
    """``prefix`` then ``items`` joined by ``sep``, wrapped at 100 columns between items where possible."""
    lines, line = [], prefix
    for i, item in enumerate(items):
        piece = item + (sep.rstrip() if i < len(items) - 1 else "")
        if len(line) + 1 + len(piece) > 100 and line.strip():
            lines.append(line)
            line = "    " + piece
        else:
            line = (line + " " + piece) if line else piece
    lines.append(line)
    return "\n".join(textwrap.fill(ln, width=100, subsequent_indent="    ") if len(ln) > 100 else ln
                     for ln in lines)


def print_table(results, members=None):
    trials = sorted({t for r in results.values() for t in r})
    labels = short_labels(trials)
    cols = [labels[t] for t in trials] + ["MEAN"]
    rows = {}
    for n, per in results.items():
        cells = {labels[t]: per[t] for t in per}
        cells["MEAN"] = mean_of(per)
        rows[n] = cells
    print_blocks("BROAD RMSE in degrees per trial (movement samples); '-': not reported (6D heading)", rows, cols)
    legend = [f"{labels[t]} {t[len(labels[t]):].lstrip('_')}" if t.startswith(labels[t]) else f"{labels[t]} {t}"
              for t in trials]
    print("\n" + _wrapped("trials:", legend))
    if members is None:
        return
    gcols = list(members) + ["all"]
    print()
    print_blocks("BROAD group means, RMSE in degrees", group_rows(results, members), gcols)
    print("\n" + _wrapped("groups:", [f"{g} = {', '.join(labels[t] for t in ts) or 'none'}"
                                       for g, ts in members.items()]))


def margins(results) -> list:
    """The project's margins as ``[{"label", "ours", "theirs", "metric", "ours_deg", "theirs_deg",
    "margin_deg", "margin_pct", "pass"}]`` (``pass`` ``None`` where a method was not run)."""
    out = []
    for label, ours, theirs, metric in MARGINS:
        m = {"label": label, "ours": ours, "theirs": theirs, "metric": metric,
             "ours_deg": None, "theirs_deg": None, "margin_deg": None, "margin_pct": None, "pass": None}
        if ours in results and theirs in results:
            a, b = mean_of(results[ours])[metric], mean_of(results[theirs])[metric]
            m.update(ours_deg=a, theirs_deg=b, margin_deg=b - a, margin_pct=100.0 * (b - a) / b, **{"pass": a < b})
        out.append(m)
    if "coahrs paper" in results:
        a = mean_of(results["coahrs paper"])["total"]
        out.append({"label": f"coahrs paper <= {PAPER_TARGET:.2f} deg, mean total", "ours": "coahrs paper",
                    "theirs": None, "metric": "total", "ours_deg": a, "theirs_deg": PAPER_TARGET,
                    "margin_deg": PAPER_TARGET - a, "margin_pct": 100.0 * (PAPER_TARGET - a) / PAPER_TARGET,
                    "pass": a <= PAPER_TARGET})
    return out


def print_margins(ms):
    print("\nmargins (default parameters, mean over all trials):")
    for m in ms:
        if m["pass"] is None:
            print(f"  n/a   {m['label']}: {m['theirs']!r} or {m['ours']!r} was not run")
            continue
        verdict = "PASS" if m["pass"] else "FAIL"
        print(f"  {verdict}  {m['label']}: {m['ours_deg']:.2f} vs {m['theirs_deg']:.2f}, "
              f"margin {m['margin_deg']:+.2f} deg ({m['margin_pct']:+.1f} %)")


def ablation_table():
    table = {"extended (default)": (run_coahrs_extended, None)}
    for name, params in ABLATIONS.items():
        table[name] = (functools.partial(run_coahrs, variant="extended", **params), None)
    return table


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(ap)
    ap.add_argument("--json", type=Path, help="also write all results (trials, means, groups, margins) as JSON here")
    ap.add_argument("--ablation", action="store_true",
                    help="also run coahrs extended with each extension in ABLATIONS switched off in turn")
    args = ap.parse_args(argv)
    trial_files(args.data)  # a clear exit before anything runs when --data has no trials
    t0 = time.perf_counter()
    recordings = {}
    results = evaluate(args.data, recordings=recordings)
    trials = sorted({t for r in results.values() for t in r})
    members = group_members(args.data, trials)
    print_table(results, members)
    ms = margins(results)
    print_margins(ms)

    ablation = None
    if args.ablation:
        ablation = evaluate(args.data, table=ablation_table(), recordings=recordings)
        print()
        print_blocks("ablation of coahrs extended (one change each, else defaults): group means, RMSE in degrees",
                     group_rows(ablation, members), list(members) + ["all"])
        print("\n" + _wrapped("ablations:", [f"{n} = {', '.join(f'{k}={v!r}' for k, v in p.items())}"
                                              for n, p in ABLATIONS.items()]))

    wall = time.perf_counter() - t0
    per_method = {n: sum(s["seconds"] for s in r.values()) for n, r in results.items()}
    print("\n" + _wrapped(f"run time {wall:.1f} s; estimation time per method:",
                           [f"{n} {s:.1f} s" for n, s in per_method.items()], sep=", "))

    if args.json:
        payload = {
            "data": str(args.data),
            "metrics": list(METRICS),
            "six_d_methods": sorted(SIX_D & set(results)),
            "methods": {n: {"trials": r, "mean": mean_of(r), "groups": group_means(r, members)}
                        for n, r in results.items()},
            "groups": members,
            "margins": ms,
            "ablation": None if ablation is None else {
                "settings": {"extended (default)": {}, **ABLATIONS},
                "runs": {n: {"trials": r, "mean": mean_of(r), "groups": group_means(r, members)}
                         for n, r in ablation.items()},
            },
            "seconds": wall,
        }
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(payload, indent=2))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
