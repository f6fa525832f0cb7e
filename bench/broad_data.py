"""Where the BROAD trials are, for every benchmark's ``--data DIR``.

BROAD (Laidig, Caruso, Cereatti, Seel, "BROAD — A Benchmark for Robust Inertial Orientation
Estimation", *Data* 6(7):72, 2021, doi:10.3390/data6070072, CC-BY-4.0) is published as a
repository: https://github.com/dlaidig/broad. ``--data`` takes either

- a clone of that repository (the trials in its ``data_hdf5/``, the trial list in
  ``data_mat/trials.json``), or
- a folder of BROAD ``.hdf5`` trials with an optional ``trials.json`` beside them (the layout of
  this project's development copy, ``../shared/data/broad``, the default).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List, Optional

#: The default ``--data``: the development copy next to a checkout of this project.
DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
#: Where BROAD comes from, for the messages.
SOURCE = "BROAD: git clone https://github.com/dlaidig/broad (CC-BY-4.0) and pass --data broad"


def trial_folder(data) -> Path:
    """The folder holding the ``.hdf5`` trials of ``data`` (its ``data_hdf5/`` in a BROAD clone)."""
    data = Path(data)
    return data / "data_hdf5" if (data / "data_hdf5").is_dir() else data


def trial_files(data) -> List[Path]:
    """The BROAD ``.hdf5`` trials under ``data``, sorted; SystemExit naming the folder and where BROAD
    comes from when there are none."""
    folder = trial_folder(data)
    files = sorted(folder.glob("*.hdf5")) if folder.is_dir() else []
    if not files:
        what = "not found" if not Path(data).is_dir() else "holds no BROAD .hdf5 trials"
        raise SystemExit(f"--data {data}: {what} ({SOURCE})")
    return files


def trial_file(data, trial: str) -> Path:
    """The file of one trial (its file stem) under ``data``; SystemExit when it is absent."""
    path = trial_folder(data) / f"{trial}.hdf5"
    if not path.is_file():
        raise SystemExit(f"--data {data}: trial {trial} not found at {path} ({SOURCE})")
    return path


def trials_json(data) -> Optional[Path]:
    """BROAD's trial list (``trials.json``: groups of each trial), or None where ``data`` has none."""
    data = Path(data)
    for path in (data / "trials.json", data / "data_mat" / "trials.json", trial_folder(data) / "trials.json"):
        if path.is_file():
            return path
    return None


def add_data_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--data DIR`` option, the same in every benchmark."""
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help=f"BROAD trials: a clone of BROAD's repository (data_hdf5/) or a folder of its .hdf5 "
                             f"files (default {DEFAULT_DATA})")
