"""Magnetometer hard- and soft-iron calibration: :mod:`coahrs.calibration` and ``coahrs calibrate-mag``.

The model is ``raw = D h + o`` (``h`` the true field, ``|h| = B``; ``D`` symmetric positive
definite soft iron; ``o`` hard iron).  For a symmetric ``D`` the fit must give
``matrix = (radius / B) D⁻¹`` and ``offset = o``; the tolerances below are a few times what the
simulated noise (σ = 1e-3 B per axis, the MTi's figure in :class:`coahrs.sim.SensorModel`) leaves.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples
from scipy.spatial.transform import Rotation

import coahrs
from coahrs import sim
from coahrs.calibration import (
    COVERAGE_BINS,
    MIN_SAMPLES,
    CalibrationError,
    CalibrationWarning,
    MagCalibration,
    as_calibration,
    fit_mag_calibration,
    load_mag_calibration,
)
from coahrs.cli import main
from coahrs.io import Recording, read_orientation, write_recording

BROAD = Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
TRIAL33 = BROAD / "33_disturbed_attached_magnet_2cm.hdf5"

NOISE_REL = 1e-3          # magnetometer noise per axis relative to the field norm (MTi)
OFFSET_TOL = 3e-3         # |offset error| / B
MATRIX_TOL = 3e-3         # largest |matrix error| relative to the largest entry


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def random_spd(rng, lo=0.7, hi=1.4):
    """A symmetric positive definite soft-iron matrix: random axes, gains in [lo, hi]."""
    q = Rotation.random(random_state=rng).as_matrix()
    return q @ np.diag(rng.uniform(lo, hi, 3)) @ q.T


def directions(rng, n, cone_deg=None):
    """``n`` unit vectors, uniform on the sphere or in a cone of half-angle ``cone_deg`` about a
    random axis (the field seen from a sensor that only tilts a little)."""
    out = []
    while sum(len(a) for a in out) < n:
        d = rng.standard_normal((4 * n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        if cone_deg is not None:
            d = d[d[:, 2] > np.cos(np.radians(cone_deg))]
        out.append(d)
    d = np.concatenate(out)[:n]
    return d if cone_deg is None else Rotation.random(random_state=rng).apply(d)


def distort(h, D, o, rng, noise=NOISE_REL):
    """``D h + o`` plus white noise of ``noise · |h|`` per axis."""
    b = float(np.median(np.linalg.norm(h, axis=1)))
    return h @ D.T + o + rng.standard_normal(h.shape) * (noise * b)


def fit_quietly(mag, **kw):
    """Fit, failing on any CalibrationWarning (the data of these tests are good)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        return fit_mag_calibration(mag, **kw)


def check_recovery(cal, D, o, B, field_norm):
    """The fit undoes ``D`` and ``o`` to the tolerances; ``field_norm`` None: the scale is
    ``det(D)^(1/3)`` (the geometric-mean radius ``B det(D)^(1/3)``)."""
    Dinv = np.linalg.inv(D)
    scale = 1.0 if field_norm is not None else np.linalg.det(D) ** (1.0 / 3.0)
    expect = scale * Dinv
    assert np.max(np.abs(cal.offset - o)) <= OFFSET_TOL * B, (cal.offset, o)
    assert np.max(np.abs(cal.matrix - expect)) <= MATRIX_TOL * np.max(np.abs(expect)), (cal.matrix, expect)
    radius = field_norm if field_norm is not None else B * np.linalg.det(D) ** (1.0 / 3.0)
    assert cal.radius == pytest.approx(radius, rel=2e-3)
    assert np.array_equal(cal.matrix, cal.matrix.T)
    assert np.all(np.linalg.eigvalsh(cal.matrix) > 0)


# ---------------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------------


@examples(12)
@given(seed=st.integers(0, 2**32 - 1), B=st.floats(0.3, 200.0), offset_b=st.floats(0.0, 3.0),
       n=st.integers(300, 3000), given_norm=st.booleans())
def test_fit_recovers_hard_and_soft_iron(seed, B, offset_b, n, given_norm):
    rng = np.random.default_rng(seed)
    D = random_spd(rng)
    o = offset_b * B * directions(rng, 1)[0]             # offsets up to 3 field norms
    raw = distort(B * directions(rng, n), D, o, rng)
    field_norm = B if given_norm else None
    cal = fit_quietly(raw, field_norm=field_norm)
    check_recovery(cal, D, o, B, field_norm)
    # Calibrated norms constant within the noise: σ·|Dinv| per axis, at most ~2σ relative for
    # gains down to 0.7 (RMS of the radial part; the max over n samples is ~4 σ of that).
    norms = np.linalg.norm(cal.apply(raw), axis=1) / cal.radius - 1.0
    assert np.sqrt(np.mean(norms ** 2)) < 3 * NOISE_REL / 0.7
    assert cal.rms_after_pct == pytest.approx(100 * np.sqrt(np.mean(norms ** 2)))
    assert cal.max_after_pct == pytest.approx(100 * np.max(np.abs(norms)))
    assert cal.samples == n and cal.coverage > 0.9 and cal.coverage_bins == COVERAGE_BINS[0] * COVERAGE_BINS[1]
    assert cal.condition == pytest.approx(np.linalg.cond(D), rel=1e-2)
    if offset_b > 0.3:                                    # a real distortion: the fit must show it
        assert cal.rms_before_pct > 5 * cal.rms_after_pct


@pytest.mark.parametrize("seed", [3, 11])
def test_fit_on_simulated_rotation(seed):
    """The field of a simulated tumbling motion (coahrs.sim), distorted: recovered."""
    rng = np.random.default_rng(seed)
    B = 48.0
    m = sim.make_recording("random", duration_s=40.0, rate_hz=100.0, seed=seed, field_norm=B,
                           freq_hz=(0.02, 0.2), max_rate_dps=200.0)
    D, o = random_spd(rng), np.array([12.0, -30.0, 21.0])
    cal = fit_quietly(m.mag @ D.T + o, field_norm=B)
    check_recovery(cal, D, o, B, B)
    assert cal.coverage > 0.7
    assert cal.rms_after_pct < 0.5 < 10 < cal.rms_before_pct


def test_exact_data_exact_fit():
    rng = np.random.default_rng(0)
    D, o = random_spd(rng), np.array([0.3, -0.2, 0.5])
    cal = fit_mag_calibration(directions(rng, 200) @ D.T + o, field_norm=1.0)
    assert np.allclose(cal.offset, o, rtol=0, atol=1e-12)
    assert np.allclose(cal.matrix, np.linalg.inv(D), rtol=0, atol=1e-12)
    assert cal.rms_after_pct < 1e-10


def test_li_griffiths_fallback_is_exact():
    """The ellipsoid-specific fit (used where the general quadric is not an ellipsoid) recovers
    an ellipsoid with axis ratio under 2 exactly from exact data."""
    from coahrs.calibration import _ellipsoid_of_quadric, _fit_li_griffiths

    rng = np.random.default_rng(9)
    D, o = random_spd(rng, 0.75, 1.45), np.array([0.4, -0.1, 0.2])
    centre, shape = _ellipsoid_of_quadric(*_fit_li_griffiths(directions(rng, 300) @ D.T + o))
    assert np.allclose(centre, o, atol=1e-12) and np.allclose(shape, np.linalg.inv(D @ D), atol=1e-12)


@examples(8)
@given(seed=st.integers(0, 2**32 - 1), cone=st.floats(10.0, 40.0))
def test_poor_coverage_warns(seed, cone):
    """Orientations within a small cone: the fit is unreliable and says so."""
    rng = np.random.default_rng(seed)
    raw = distort(50.0 * directions(rng, 600, cone_deg=cone), random_spd(rng), rng.uniform(-50, 50, 3), rng)
    with pytest.warns(CalibrationWarning, match="magnetometer calibration"):
        fit_mag_calibration(raw)


def test_coverage_figure():
    rng = np.random.default_rng(1)
    with pytest.warns(CalibrationWarning, match="cover only 17 %"):
        cal = fit_mag_calibration(_top_cap(rng), field_norm=1.0)
    assert cal.coverage == pytest.approx(8 / 48)          # the top band: 8 sectors of 48 bins
    assert "8 of 48 direction bins (17 %)" in cal.report() and "unreliable" in cal.report()


def _top_cap(rng):
    """Exact unit vectors with z > 0.7 (inside the top band, z > 2/3, of the coverage bins)."""
    d = directions(rng, 20000)
    return d[d[:, 2] > 0.7][:1000]


def test_sensor_at_rest_warns():
    """A sensor that never moved: the fit follows the noise, and the residual says so."""
    rng = np.random.default_rng(2)
    raw = np.array([10.0, 20.0, -40.0]) + 0.02 * 45 * rng.standard_normal((3000, 3))
    with pytest.warns(CalibrationWarning, match="not steady|do not determine"):
        fit_mag_calibration(raw)


@pytest.mark.parametrize("mag, match", [
    (np.zeros((100, 2)), r"mag must have shape \(N, 3\); got shape \(100, 2\)"),
    (np.zeros(3), r"mag must have shape \(N, 3\); got shape \(3,\)"),
    (np.zeros((100, 3, 1)), r"mag must have shape \(N, 3\)"),
    ([["a", "b", "c"]] * 60, "mag must be a numeric array"),
    (np.full((200, 3), np.nan), "mag has no finite rows"),
    (np.full((200, 3), np.inf), "mag has no finite rows"),
    (np.ones((MIN_SAMPLES - 1, 3)), "mag has 49 finite rows; the fit needs at least 50"),
    (np.ones((500, 3)), "mag: all finite rows are the same reading"),
])
def test_bad_input(mag, match):
    with pytest.raises(ValueError, match=match):
        fit_mag_calibration(mag)


def test_degenerate_samples():
    """Noise-free samples on one circle (a sensor turned about one axis only) or a line."""
    phi = np.linspace(0, 2 * np.pi, 400)
    circle = np.column_stack([30 * np.cos(phi), 30 * np.sin(phi), np.full_like(phi, 20.0)])
    with pytest.raises(ValueError, match="mag: the samples do not determine an ellipsoid.*degenerate"):
        fit_mag_calibration(circle)
    line = np.outer(np.linspace(-1, 1, 300), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="mag: .*degenerate"):
        fit_mag_calibration(line)


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "abc", [1, 2]])
def test_bad_field_norm(bad):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="field_norm must be a positive number"):
        fit_mag_calibration(directions(rng, 100), field_norm=bad)


def test_nan_rows_ignored():
    rng = np.random.default_rng(4)
    raw = distort(40.0 * directions(rng, 500), random_spd(rng), np.array([5.0, 6.0, -7.0]), rng)
    holes = raw.copy()
    holes[::7] = np.nan
    holes[3, 1] = np.inf
    cal = fit_quietly(holes)
    keep = np.all(np.isfinite(holes), axis=1)
    ref = fit_quietly(raw[keep])
    assert cal.samples == int(keep.sum())
    assert np.array_equal(cal.offset, ref.offset) and np.array_equal(cal.matrix, ref.matrix)
    out = cal.apply(holes)
    assert np.all(np.isnan(out[::7])) and np.all(np.isfinite(out[keep]))


def test_apply_shapes():
    cal = MagCalibration(offset=[1.0, 2.0, 3.0], matrix=np.diag([2.0, 1.0, 0.5]), radius=1.0)
    assert np.array_equal(cal.apply([2.0, 4.0, 7.0]), [2.0, 2.0, 2.0])
    assert cal.apply(np.zeros((5, 3))).shape == (5, 3)
    with pytest.raises(ValueError, match=r"mag must have shape \(N, 3\) or \(3,\)"):
        cal.apply(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="matrix is not positive definite"):
        MagCalibration(offset=[0, 0, 0], matrix=np.diag([1.0, -1.0, 1.0]), radius=1.0)
    with pytest.raises(ValueError, match="offset must be 3 numbers"):
        MagCalibration(offset=[0, 0], matrix=np.eye(3), radius=1.0)


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(7)
    raw = distort(49.0 * directions(rng, 1000), random_spd(rng), np.array([-20.0, 13.0, 41.0]), rng)
    return fit_quietly(raw, unit="uT")


def same(a: MagCalibration, b: MagCalibration):
    assert np.array_equal(a.offset, b.offset) and np.array_equal(a.matrix, b.matrix)
    for k in ("radius", "unit", "samples", "rms_before_pct", "max_before_pct", "rms_after_pct",
              "max_after_pct", "coverage", "coverage_bins", "method", "condition"):
        assert getattr(a, k) == getattr(b, k), k


def test_save_load_round_trip_exact(fitted, tmp_path):
    path = tmp_path / "cal.json"
    fitted.save(path)
    back = load_mag_calibration(path)
    same(fitted, back)
    same(fitted, as_calibration(str(path)))
    same(fitted, as_calibration(path))
    same(fitted, as_calibration(fitted.as_dict()))
    assert as_calibration(fitted) is fitted
    data = json.loads(path.read_text())
    assert data["format"] == "coahrs-mag-calibration" and data["version"] == 1 and data["unit"] == "uT"
    assert [p.name for p in tmp_path.iterdir()] == ["cal.json"]          # no temporary file left
    assert "hard-iron offset" in back.report() and "coverage" in back.report()
    # A hand-made dict: offset, matrix and radius are enough.
    hand = as_calibration({"offset": [1, 2, 3], "matrix": np.eye(3).tolist(), "radius": 50})
    assert np.array_equal(hand.apply([1, 2, 4]), [0.0, 0.0, 1.0]) and hand.samples is None
    with pytest.raises(TypeError, match="mag_calibration must be"):
        as_calibration(3)
    with pytest.raises(CalibrationError, match="^mag_calibration: missing key 'radius'"):
        as_calibration({"offset": [1, 2, 3], "matrix": np.eye(3).tolist()})


def test_save_is_atomic(fitted, tmp_path, monkeypatch):
    """A failure while writing leaves the old file as it was and no temporary file."""
    path = tmp_path / "cal.json"
    path.write_text("old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr("os.fsync", boom)
    with pytest.raises(OSError, match="disk full"):
        fitted.save(path)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["cal.json"]


def _good(fitted):
    return fitted.as_dict()


@pytest.mark.parametrize("change, match", [
    (lambda d: "", "empty file"),
    (lambda d: "{not json", "not valid JSON: .* \\(line 1, column 2\\)"),
    (lambda d: [1, 2], "a calibration is a JSON object"),
    (lambda d: {k: v for k, v in d.items() if k != "format"}, "missing key 'format'"),
    (lambda d: {**d, "format": "coahrs orientation"}, "format is 'coahrs orientation'"),
    (lambda d: {k: v for k, v in d.items() if k != "version"}, "missing key 'version'"),
    (lambda d: {**d, "version": 2}, "version 2 is newer"),
    (lambda d: {**d, "version": "1"}, "version must be a positive integer"),
    (lambda d: {k: v for k, v in d.items() if k != "offset"}, "missing key 'offset'"),
    (lambda d: {k: v for k, v in d.items() if k != "matrix"}, "missing key 'matrix'"),
    (lambda d: {**d, "offset": [1.0, 2.0]}, "offset must be 3 numbers"),
    (lambda d: {**d, "offset": [1.0, "2", 3.0]}, "offset must be 3 numbers"),
    (lambda d: {**d, "matrix": [[1, 0], [0, 1], [0, 0]]}, "matrix must be 3 rows of 3 numbers"),
    (lambda d: {**d, "matrix": [[1, 0, 0], [0, 1, 0], [0, 0, True]]}, "matrix must be 3 rows of 3 numbers"),
    (lambda d: json.dumps({**d, "offset": [12345.5, 0, 0]}).replace("12345.5", "1e400"), "offset must be finite"),
    (lambda d: {**d, "offset": [float("inf"), 0, 0]}, "non-finite number Infinity"),
    (lambda d: {**d, "matrix": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "matrix is not symmetric"),
    (lambda d: {**d, "matrix": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}, "matrix is not positive definite"),
    (lambda d: {**d, "matrix": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}, "matrix is zero"),
    (lambda d: {**d, "radius": -1.0}, "radius must be a positive number"),
    (lambda d: {**d, "unit": 5}, "unit must be a string"),
    (lambda d: {**d, "quality": {"samples": -3}}, "quality.samples must be a non-negative integer"),
])
def test_load_errors(fitted, tmp_path, change, match):
    path = tmp_path / "cal.json"
    content = change(_good(fitted))
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(CalibrationError, match=f"^{str(path)}: .*{match}") as info:
        load_mag_calibration(path)
    assert isinstance(info.value, ValueError) and info.value.path == str(path)


def test_load_errors_files(tmp_path):
    missing = tmp_path / "nothere.json"
    with pytest.raises(CalibrationError, match=f"^{missing}: no such file$"):
        load_mag_calibration(missing)
    nan = tmp_path / "nan.json"
    nan.write_text('{"format": "coahrs-mag-calibration", "version": 1, "offset": [NaN, 0, 0]}')
    with pytest.raises(CalibrationError, match="non-finite number NaN"):
        load_mag_calibration(nan)
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match="not a text file"):
        load_mag_calibration(binary)
    with pytest.raises(CalibrationError, match="is a folder"):
        load_mag_calibration(tmp_path)


# ---------------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------------

B_SIM = 50.0
D_SIM = np.array([[1.15, 0.08, -0.05], [0.08, 0.92, 0.06], [-0.05, 0.06, 1.05]])
O_SIM = np.array([22.0, -35.0, 14.0])


@pytest.fixture(scope="module")
def distorted_file(tmp_path_factory):
    """A simulated tumbling recording (truth as reference) whose magnetometer has hard and soft
    iron, written with coahrs.io.write_recording."""
    m = sim.make_recording("random", duration_s=60.0, rate_hz=100.0, seed=5, field_norm=B_SIM,
                           freq_hz=(0.02, 0.2), max_rate_dps=200.0)
    rec = Recording(gyr=m.gyr, acc=m.acc, mag=m.mag @ D_SIM.T + O_SIM, rate_hz=m.rate_hz, reference=m.quat,
                    reference_frame=m.frame, t_s=m.t_s, name="distorted",
                    units={"gyr": "rad/s", "acc": "m/s2", "mag": "uT"})
    path = tmp_path_factory.mktemp("cal") / "distorted.npz"
    write_recording(path, rec)
    return path


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def heading_rms(path):
    return float(np.sqrt(np.nanmean(read_orientation(path)["err_heading_deg"] ** 2)))


def test_cli_calibrate_and_run(distorted_file, tmp_path, capsys):
    cal_path = tmp_path / "cal.json"
    code, out, err = run_cli(capsys, "calibrate-mag", distorted_file, "-o", cal_path)
    assert code == 0, err
    assert "hard-iron offset" in out and "coverage" in out and f"wrote {cal_path}" in out
    cal = load_mag_calibration(cal_path)
    scale = np.linalg.det(D_SIM) ** (1 / 3)
    assert np.max(np.abs(cal.offset - O_SIM)) < OFFSET_TOL * B_SIM
    assert np.max(np.abs(cal.matrix - scale * np.linalg.inv(D_SIM))) < MATRIX_TOL * 1.2
    assert cal.unit == "uT" and cal.rms_after_pct < 0.5 and cal.rms_before_pct > 20

    code, out, err = run_cli(capsys, "calibrate-mag", distorted_file, "-o", cal_path, "--json",
                             "--field-norm", B_SIM)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["input"] == str(distorted_file) and summary["radius"] == B_SIM
    assert summary["quality"]["rms_after_pct"] < 0.5 and summary["quality"]["coverage"] > 0.7

    raw_out, cal_out, chunked_out = tmp_path / "raw.csv", tmp_path / "cal.csv", tmp_path / "chunked.csv"
    assert run_cli(capsys, "run", distorted_file, "--variant", "paper", "-o", raw_out)[0] == 0
    code, out, err = run_cli(capsys, "run", distorted_file, "--variant", "paper", "--mag-calibration", cal_path,
                               "-o", cal_out)
    assert code == 0, err
    assert "with calibrated magnetometer" in " ".join(out.split())
    assert run_cli(capsys, "run", distorted_file, "--variant", "paper", "--mag-calibration", cal_path, "--chunk-samples", 777,
                   "-o", chunked_out)[0] == 0
    # Calibrating each chunk is calibrating the whole: the same result to the last bit.
    assert np.array_equal(read_orientation(cal_out)["quat"], read_orientation(chunked_out)["quat"])
    raw_err, cal_err = heading_rms(raw_out), heading_rms(cal_out)
    # Observed (seed 5): heading RMSE 14.2° with the distorted magnetometer, 1.2° calibrated.
    assert cal_err < 0.25 * raw_err and cal_err < 2.0, (raw_err, cal_err)

    code, out, err = run_cli(capsys, "eval", distorted_file, "--variant", "paper", "--mag-calibration", cal_path, "--json")
    assert code == 0, err
    assert json.loads(out)["heading_rmse_deg"] == pytest.approx(cal_err, rel=1e-3)    # eval calibrates too


def test_cli_errors(distorted_file, tmp_path, capsys):
    code, out, err = run_cli(capsys, "calibrate-mag", distorted_file, "-o", tmp_path / "cal.txt")
    assert code == 2 and "the calibration is written as .json" in err
    code, out, err = run_cli(capsys, "calibrate-mag", tmp_path / "nothere.npz", "-o", tmp_path / "c.json")
    assert code == 1 and "no such file" in err
    # No magnetometer.
    m = sim.make_recording("static", duration_s=2.0, rate_hz=100.0, seed=1)
    nomag = tmp_path / "nomag.npz"
    write_recording(nomag, Recording(gyr=m.gyr, acc=m.acc, mag=None, rate_hz=100.0, t_s=m.t_s))
    code, out, err = run_cli(capsys, "calibrate-mag", nomag, "-o", tmp_path / "c.json")
    assert code == 1 and err.strip() == f"coahrs: error: {nomag}: the recording has no magnetometer columns"
    # Too few samples: one line naming the file and the problem.
    short = tmp_path / "short.npz"
    write_recording(short, Recording(gyr=m.gyr[:20], acc=m.acc[:20], mag=m.mag[:20], rate_hz=100.0, t_s=m.t_s[:20]))
    code, out, err = run_cli(capsys, "calibrate-mag", short, "-o", tmp_path / "c.json")
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert f"{short}: mag has 20 finite rows; the fit needs at least 50" in err
    assert not (tmp_path / "c.json").exists()
    # A sensor at rest: written, with a warning on stderr.
    rest = tmp_path / "rest.npz"
    write_recording(rest, Recording(gyr=m.gyr, acc=m.acc, mag=m.mag, rate_hz=100.0, t_s=m.t_s))
    code, out, err = run_cli(capsys, "calibrate-mag", rest, "-o", tmp_path / "c.json")
    assert code == 0 and "coahrs: warning: magnetometer calibration:" in err and "unreliable" in out
    # A corrupt calibration file for run: exit 1, "FILE: problem".
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "coahrs-mag-calibration", "version": 1, "offset": [0, 0], "matrix": [], "radius": 1}')
    code, out, err = run_cli(capsys, "run", distorted_file, "--mag-calibration", bad, "-o", tmp_path / "o.csv")
    assert code == 1 and err.strip() == f"coahrs: error: {bad}: offset must be 3 numbers; got [0, 0]"
    assert not (tmp_path / "o.csv").exists()


# ---------------------------------------------------------------------------------------------
# Real data: BROAD trial 33, a magnet attached 2 cm from the sensor
# ---------------------------------------------------------------------------------------------


@pytest.mark.skipif(not TRIAL33.is_file(),
                    reason=f"BROAD trial {TRIAL33.name} not found in {BROAD} (not shipped with a clone)")
def test_broad_trial33_attached_magnet():
    """Trial 33: at rest without the magnet to ~40 s, the magnet put on at 40-44 s (at rest),
    moved with the magnet 46-97 s, magnet taken off at ~97 s, moved without it to 134 s, at
    rest after (seen in the norm of the field, 44.4 µT without the magnet).  The calibration is
    fitted to the samples 44-96 s, where the magnet (hard iron) moves with the sensor.

    Observed: offset ≈ (-3.8, 0.2, 27.5) µT, matrix ≈ identity (condition number 1.02), radius
    44.7 µT; RMS norm deviation 32.8 % before, 1.8 % after (max 90.7 % → 8.6 %; the myon
    sensor's own noise is ~1.5 % RMS at rest), coverage 28 of 48 bins (58 %).  The heading
    RMSE of the observer over those samples drops from 8.2° to 2.9°.  Fitted to the whole trial
    (two fields: with and without the magnet) the fit is flagged.
    """
    from coahrs.io import read_recording

    rec = read_recording(TRIAL33)
    seg = rec.slice(int(44 * rec.rate_hz), int(96 * rec.rate_hz))
    cal = fit_quietly(seg.mag, unit=rec.units["mag"])
    assert cal.rms_before_pct > 25.0 and cal.rms_after_pct < 2.5
    assert cal.rms_after_pct < cal.rms_before_pct / 10
    assert cal.coverage >= 0.5 and cal.condition < 1.1
    undisturbed = float(np.median(np.linalg.norm(rec.mag[: int(35 * rec.rate_hz)], axis=1)))
    assert cal.radius == pytest.approx(undisturbed, rel=0.03)       # the magnet adds a constant field
    head = {}
    for name, mag in (("raw", seg.mag), ("calibrated", cal.apply(seg.mag))):
        q = coahrs.estimate(seg.gyr, seg.acc, mag, rate_hz=seg.rate_hz, frame=seg.reference_frame, variant="paper")
        head[name] = coahrs.error_summary(q, seg.reference, seg.mask).heading
    assert head["calibrated"] < 0.5 * head["raw"], head
    with pytest.warns(CalibrationWarning) as caught:
        fit_mag_calibration(rec.mag)
    assert any("not steady" in str(w.message) for w in caught)
