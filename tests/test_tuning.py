"""Tuning (coahrs.tuning, ``coahrs tune``) on short simulated recordings with exact references.

Three 20-s, 100-Hz recordings (robot, human segment, random rotation; MTi noise and a 0.1 deg/s gyro
bias) written with ``write_recording``: the fit beats a deliberately bad start, does not depend on
the number of workers or the executor, reports held-out scores per fold scheme, survives parameter
values the estimator rejects, and its parameter file round-trips into ``coahrs run --params``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import coahrs
from coahrs import sim, tuning
from coahrs.io import Recording, read_recording, write_recording

BAD = {"k_sat": 0.05, "k_lin": 5.0, "boundary_layer": 0.3, "mag_weight": 30.0}


def _recording(kind, seed, frame="NED"):
    m = sim.make_recording(kind, duration_s=20.0, rate_hz=100.0, frame=frame, seed=seed,
                           sensor=sim.SensorModel(gyr_bias_rps=np.radians(0.1)))
    return Recording(gyr=m.gyr, acc=m.acc, mag=m.mag, rate_hz=m.rate_hz, reference=m.quat, reference_frame=frame,
                     t_s=m.t_s, name=f"sim-{kind}")


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tuning")
    paths = []
    for seed, (kind, frame) in enumerate([("robot", "NED"), ("human", "ENU"), ("random", "NED")]):
        p = folder / f"sim_{kind}.npz"
        write_recording(p, _recording(kind, seed, frame))
        paths.append(str(p))
    return paths


@pytest.fixture(scope="module")
def fitted(data):
    """Paper mode from the bad start, no folds, in-process."""
    return tuning.tune(data, start=BAD, max_evals=30, folds=None, workers=1, variant="paper")


def cli(*args, expect=0, cwd=None):
    r = subprocess.run([sys.executable, "-m", "coahrs", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, env=dict(os.environ, MPLBACKEND="Agg"), timeout=120)
    assert r.returncode == expect, f"exit {r.returncode} (expected {expect})\n{r.stdout}\n{r.stderr}"
    return r


# ------------------------------------------------------------------------------------------------
# The fit
# ------------------------------------------------------------------------------------------------


def test_fit_beats_the_bad_start(fitted, data):
    r = fitted
    assert r.variant == "paper" and r.folds is None and r.held_out is None and r.held_out_score is None
    assert r.start_params == BAD                      # the start is scored exactly as given
    assert math.isfinite(r.start_score) and r.score < 0.8 * r.start_score
    assert set(r.params) == set(tuning.SEARCH_SPACES["paper"])
    for name, (lo, hi, _) in tuning.SEARCH_SPACES["paper"].items():
        assert lo <= r.params[name] <= hi
    assert r.recordings == data and len(r.per_recording) == len(data) == len(r.baseline_per_recording)
    assert r.score == pytest.approx(np.mean(r.per_recording), rel=1e-12)
    assert 1 < r.n_evals <= 1 + 30 and r.n_runs >= r.n_evals and r.seconds > 0
    # the score is what coahrs.estimate + error_summary give, in the reference's frame
    for path, score in zip(data, r.per_recording):
        rec = read_recording(path)
        q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, timestamps_s=rec.t_s, frame=rec.reference_frame, variant="paper",
                            **r.params)
        assert coahrs.error_summary(q, rec.reference, rec.mask).total == score
    json.dumps(r.as_dict(), allow_nan=False)


def test_workers_and_executors_do_not_change_the_result(fitted, data):
    two = tuning.tune(data, start=BAD, max_evals=30, folds=None, workers=2, variant="paper")
    assert two.params == fitted.params and two.score == fitted.score
    assert two.per_recording == fitted.per_recording and two.n_evals == fitted.n_evals
    with ThreadPoolExecutor(2) as ex:                 # any Executor-like object, recordings by path
        other = tuning.tune(data, start=BAD, max_evals=30, folds=None, executor=ex, variant="paper")
    assert other.params == fitted.params and other.score == fitted.score
    # Recording objects (not paths) in worker processes: loaded once by the initializer
    recs = [read_recording(p) for p in data]
    objs = tuning.tune(recs, start=BAD, max_evals=30, folds=None, workers=2, variant="paper")
    assert objs.params == fitted.params and objs.score == fitted.score


def test_held_out_scores(data):
    loo = tuning.tune(data, start=BAD, max_evals=20, folds="loo", variant="paper")
    assert len(loo.held_out) == len(data) and all(math.isfinite(v) for v in loo.held_out)
    assert loo.fold_test == [[0], [1], [2]] and loo.fold_train == [[1, 2], [0, 2], [0, 1]]
    assert len(loo.fold_params) == 3
    assert loo.held_out_score == pytest.approx(np.mean(loo.held_out), rel=1e-12)
    half = tuning.tune(data[:2], start=BAD, max_evals=15, variant="paper")          # split-half is the default
    assert half.folds == "split-half" and half.fold_train == [[0], [1]] and half.fold_test == [[1], [0]]
    assert len(half.held_out) == 2
    text = tuning.format_summary(loo)
    assert "Held-out mean" in text and "leave-one-out" in text and data[0] in text
    # leave one group out: each group scored with the parameters fitted on the other groups
    logo = tuning.tune(data, start=BAD, max_evals=15, folds="groups", groups=["a", "b", "a"], variant="paper")
    assert logo.fold_test == [[0, 2], [1]] and logo.fold_train == [[1], [0, 2]] and len(logo.fold_params) == 2
    assert logo.groups == ["a", "b", "a"] and logo.as_dict()["groups"] == ["a", "b", "a"]
    assert len(logo.held_out) == 3 and all(math.isfinite(v) for v in logo.held_out)
    # the held-out score of group b is that of the fit on group a's recordings alone
    alone = tuning.tune([data[0], data[2]], start=BAD, max_evals=15, folds=None, variant="paper")
    assert logo.fold_params[1] == alone.params
    assert "leave-one-group-out" in tuning.format_summary(logo)
    for groups, match in ((None, "needs groups"), (["a", "b"], "2 labels for 3 recordings"),
                          (["a", "a", "a"], "at least 2 groups")):
        with pytest.raises(ValueError, match=match):
            tuning.tune(data, folds="groups", groups=groups, max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="groups belongs to folds='groups'"):
        tuning.tune(data, folds="loo", groups=["a", "b", "a"], max_evals=3, variant="paper")


def test_rejected_values_count_as_infinite_not_a_crash(data):
    # boundary_layer must be in [1e-6, 1]: most of this space (and the start) is rejected
    space = {"boundary_layer": (1e-9, 100.0, "log"), "k_lin": (1e-3, 10.0, "log")}
    assert tuning.evaluate_params({"boundary_layer": 5.0}, "paper", data[0]) == math.inf
    r = tuning.tune(data[:2], space=space, start={"boundary_layer": 5.0}, max_evals=20, folds=None, variant="paper")
    assert r.start_score == math.inf and math.isfinite(r.score)
    assert 1e-6 <= r.params["boundary_layer"] <= 1.0
    with pytest.raises(ValueError, match="no parameter set"):
        tuning.tune(data[:1], space={"boundary_layer": (2.0, 100.0, "log")}, max_evals=5, folds=None, variant="paper")


def test_bad_inputs_name_the_problem(tmp_path, data):
    rec = _recording("robot", 9)
    rec.reference = None
    noref = tmp_path / "no_reference.npz"
    write_recording(noref, rec)
    with pytest.raises(ValueError, match="no_reference.npz.*no reference attitude"):
        tuning.tune([data[0], str(noref)], folds=None, max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="no recordings"):
        tuning.tune([], max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="unknown parameter 'k_foo' in the search space"):
        tuning.tune(data, space={"k_foo": (0.1, 1.0, "log")}, max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="unknown parameter 'k_bar' in start"):
        tuning.tune(data, start={"k_bar": 1.0}, max_evals=3, variant="paper")
    with pytest.raises(ValueError, match=r"start k_lin=50.0 is outside the search space"):
        tuning.tune(data, start={"k_lin": 50.0}, max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="'log' parameter needs low > 0"):
        tuning.search_space("paper", {"k_lin": (0.0, 1.0, "log")})
    with pytest.raises(ValueError, match="needs at least 2 recordings"):
        tuning.tune(data[:1], folds="loo", max_evals=3, variant="paper")
    with pytest.raises(ValueError, match="variant must be one of"):
        tuning.tune(data, variant="nonsense", max_evals=3)
    with pytest.raises(ValueError, match="objective must be one of"):
        tuning.tune(data, objective="yaw", max_evals=3, variant="paper")


# ------------------------------------------------------------------------------------------------
# Parameter files and the command line
# ------------------------------------------------------------------------------------------------


def test_params_file_round_trip_and_run_accepts_it(tmp_path, fitted, data):
    path = tmp_path / "tuned.json"
    tuning.save_params(path, fitted.params, variant="paper", provenance=fitted.provenance("coahrs tune ..."))
    doc = json.loads(path.read_text())
    assert doc["format"] == "coahrs-params" and doc["version"] == 1 and doc["variant"] == "paper"
    prov = doc["provenance"]
    assert prov["command"] == "coahrs tune ..." and prov["recordings"] == data and prov["score"] == fitted.score
    assert "date" in prov and "held_out" in prov
    assert tuning.load_params(path) == ("paper", fitted.params)                       # exact round trip
    assert [p.name for p in tmp_path.iterdir()] == ["tuned.json"]                    # no temporary left
    cli("run", data[0], "--params", path, "-o", tmp_path / "out.csv")
    r = cli("eval", data[0], "--params", path, "--json")
    assert json.loads(r.stdout)["total_rmse_deg"] == fitted.per_recording[0]
    # a plain object is read too, and a parameter file naming an unknown variant is a usage error
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps({"k_lin": 0.5}))
    assert tuning.load_params(plain) == (None, {"k_lin": 0.5})
    other = tmp_path / "other.json"
    tuning.save_params(other, {"k_lin": 0.5}, variant="nonsense")
    r = cli("run", data[0], "--params", other, "-o", tmp_path / "o2.csv", expect=2)
    assert "variant" in r.stderr


def test_params_file_errors_give_the_place(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "k_lin": 0.5,\n  "k_sat": ,\n}\n')
    with pytest.raises(tuning.ParamsFileError, match=r"bad\.json:3:12: not valid JSON"):
        tuning.load_params(bad)
    bad.write_text('{"format": "coahrs-params", "version": 1,\n "params": [1, 2]}')
    with pytest.raises(tuning.ParamsFileError, match=r"bad\.json:2:2: \"params\" must be a JSON object"):
        tuning.load_params(bad)
    bad.write_text('{"format": "other", "params": {}}')
    with pytest.raises(tuning.ParamsFileError, match=r"bad\.json:1:2: unknown format 'other'"):
        tuning.load_params(bad)
    bad.write_text('{"format": "coahrs-params", "version": 7, "params": {}}')
    with pytest.raises(tuning.ParamsFileError, match="version 7 is newer"):
        tuning.load_params(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(tuning.ParamsFileError, match="one JSON object"):
        tuning.load_params(bad)
    with pytest.raises(ValueError, match="cannot be written"):
        tuning.save_params(tmp_path / "nan.json", {"k_lin": float("nan")}, variant="paper")
    assert not (tmp_path / "nan.json").exists()


def test_cli_tune(tmp_path, data):
    out = tmp_path / "tuned.json"
    r = cli("tune", *data, "--variant", "paper", "--set", "k_lin=5", "--set", "lma_lambda=0.5", "--max-evals", 12,
            "--folds", "loo", "--workers", 2, "-o", out)
    text = " ".join(r.stdout.split())
    assert "default parameters" in text and "fitted" in text and "Held-out mean" in text and f"wrote {out}" in text
    for p in data:
        assert p in r.stdout
    variant, params = tuning.load_params(out)
    assert variant == "paper" and params["lma_lambda"] == 0.5                    # fixed, not tuned
    prov = json.loads(out.read_text())["provenance"]
    assert prov["command"].startswith("coahrs tune ") and "--folds loo" in prov["command"]
    assert prov["folds"] == "loo" and len(prov["held_out_per_recording"]) == 3
    cli("run", data[1], "--params", out, "-o", tmp_path / "o.parquet")
    r = cli("tune", *data, "--set", "k_foo=1", "-o", tmp_path / "x.json", expect=2)
    assert "k_foo" in r.stderr
    r = cli("tune", data[0], "-o", tmp_path / "x.json", expect=2)               # split-half needs 2
    assert "--folds none" in r.stderr
    r = cli("tune", *data, "--folds", "groups", "-o", tmp_path / "x.json", expect=2)
    assert "--folds groups needs --groups" in r.stderr
    r = cli("tune", *data, "--folds", "groups", "--groups", "a,b", "-o", tmp_path / "x.json", expect=2)
    assert "2 labels for 3 DATA" in r.stderr
    r = cli("tune", data[0], tmp_path / "missing.npz", "-o", tmp_path / "x.json", expect=1)
    assert "missing.npz" in r.stderr
    assert not (tmp_path / "x.json").exists()
    assert "--variant" in cli("run", "--help").stdout and "tune" in cli("--help").stdout
