"""bench/broad_data.py: every benchmark's ``--data DIR`` finds the BROAD trials in BROAD's own
repository layout (``data_hdf5/``, ``data_mat/trials.json``) and in a flat folder of trials, and says
where BROAD comes from when a folder has none."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("broad_data", ROOT / "bench" / "broad_data.py")
broad_data = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(broad_data)

TRIALS = ["02_undisturbed_slow_rotation_B", "30_disturbed_stationary_magnet_C"]


def _touch(folder, names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(b"")


@pytest.mark.parametrize("layout", ["clone", "flat"])
def test_trials_found_in_both_layouts(tmp_path, layout):
    trial_dir = tmp_path / "data_hdf5" if layout == "clone" else tmp_path
    _touch(trial_dir, [f"{t}.hdf5" for t in reversed(TRIALS)] + ["notes.txt"])
    listing = (tmp_path / "data_mat" if layout == "clone" else tmp_path) / "trials.json"
    listing.parent.mkdir(exist_ok=True)
    listing.write_text("{}")
    assert [p.stem for p in broad_data.trial_files(tmp_path)] == TRIALS   # sorted, .hdf5 only
    assert broad_data.trial_file(tmp_path, TRIALS[1]) == trial_dir / f"{TRIALS[1]}.hdf5"
    assert broad_data.trials_json(tmp_path) == listing


def test_no_trials_says_where_broad_comes_from(tmp_path):
    for data in (tmp_path / "missing", tmp_path):
        with pytest.raises(SystemExit) as exc:
            broad_data.trial_files(data)
        assert f"--data {data}" in str(exc.value) and "dlaidig/broad" in str(exc.value)
    with pytest.raises(SystemExit, match="trial 07_x not found"):
        broad_data.trial_file(tmp_path, "07_x")
    assert broad_data.trials_json(tmp_path) is None


def test_benchmark_command_line_refuses_an_empty_data_folder(tmp_path):
    """The accuracy benchmark stops before running anything, with the message above."""
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "broad_accuracy.py"), "--data", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "holds no BROAD .hdf5 trials" in r.stderr and "Traceback" not in r.stderr
