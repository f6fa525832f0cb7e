"""Figures (coahrs.plotting) and the HTML report (coahrs.report), without a browser.

The browser side of the report (JavaScript, 3-D view, slider) is tests/test_report_browser.py.
"""

import json
import math
import re

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib", reason="coahrs.plotting needs matplotlib")

import coahrs  # noqa: E402
from coahrs import plotting  # noqa: E402
from coahrs.io import Recording, example_recording  # noqa: E402
from coahrs.metrics import euler_errors_deg  # noqa: E402
from coahrs.plotting import (  # noqa: E402
    bode_data,
    plot_bode,
    plot_euler,
    plot_quaternions,
    plot_sensors,
    save_figure,
)
from coahrs.report import format_value, write_report  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real():
    """The shipped BROAD excerpt, its estimate in ENU (the reference's frame) and its time base."""
    rec = example_recording()
    quat = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="paper")
    t = np.arange(len(rec)) / rec.rate_hz
    return rec, quat, t


def _lines(fig, prefix):
    return [ln for ax in fig.axes for ln in ax.get_lines() if (ln.get_gid() or "").startswith(prefix)]


def _line(fig, gid):
    found = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, gid
    return found[0]


def _render(fig):
    """Draw the figure (catches errors that only appear when rendering)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    assert buf.getvalue().startswith(PNG_MAGIC)


def _synthetic(n=200, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 50.0
    euler = np.column_stack([40 * np.sin(t), 20 * np.cos(0.7 * t), 170 * np.sin(0.3 * t)])
    ref = coahrs.quat_from_euler(euler)
    est = coahrs.quat_from_euler(euler + rng.normal(0, 0.5, euler.shape))
    return t, est, ref


# --------------------------------------------------------------------------------------------
# plot_quaternions (Fig. 9)
# --------------------------------------------------------------------------------------------


def test_quaternion_figure_has_components_references_and_errors(real):
    rec, quat, t = real
    fig = plot_quaternions(t, quat, rec.reference)
    assert len(fig.axes) == 8
    assert len(_lines(fig, "estimate-")) == 4
    assert len(_lines(fig, "reference-")) == 4
    assert len(_lines(fig, "error-")) == 4
    assert fig.axes[0].get_legend() is not None
    assert all(ax.get_ylabel() for ax in fig.axes)
    assert "time (s)" in [ax.get_xlabel() for ax in fig.axes]
    assert fig.get_suptitle()
    # the shipped reference starts with NaN rows (no optical data): gaps, not zeros
    gap = np.isnan(rec.reference).any(axis=1)
    assert gap.any()
    for c in "wxyz":
        assert np.all(np.isnan(_line(fig, f"reference-{c}").get_ydata()[gap]))
        assert np.all(np.isnan(_line(fig, f"error-{c}").get_ydata()[gap]))
        assert np.all(np.isfinite(_line(fig, f"estimate-{c}").get_ydata()))
    _render(fig)


def test_quaternion_errors_align_the_sign_per_sample():
    t, est, ref = _synthetic()
    flip = np.zeros(len(t), bool)
    flip[::3] = True
    est_flipped = np.where(flip[:, None], -est, est)          # same attitudes, other sign
    fig = plot_quaternions(t, est_flipped, ref)
    err = np.column_stack([_line(fig, f"error-{c}").get_ydata() for c in "wxyz"])
    expected = est - ref                                     # est and ref have the same sign here
    assert np.max(np.abs(expected)) < 0.05
    np.testing.assert_allclose(err, expected, atol=1e-12)
    # the estimate is drawn as given; the reference is matched to it so both overlay
    np.testing.assert_allclose(_line(fig, "estimate-w").get_ydata(), est_flipped[:, 0])
    ref_w = _line(fig, "reference-w").get_ydata()
    assert np.max(np.abs(ref_w - est_flipped[:, 0])) < 0.05


def test_quaternion_figure_without_reference():
    t, est, _ = _synthetic()
    fig = plot_quaternions(t, est)
    assert len(fig.axes) == 4
    assert len(_lines(fig, "estimate-")) == 4
    assert _lines(fig, "reference-") == [] and _lines(fig, "error-") == []
    _render(fig)
    fig = plot_quaternions(None, est)                        # no time: sample index
    assert fig.axes[-1].get_xlabel() == "sample"


def test_quaternion_figure_all_nan_reference():
    t, est, ref = _synthetic()
    ref[:] = np.nan
    fig = plot_quaternions(t, est, ref)
    assert np.all(np.isnan(_line(fig, "error-x").get_ydata()))
    _render(fig)


def test_plot_shapes_are_checked():
    t, est, ref = _synthetic()
    with pytest.raises(ValueError, match="reference"):
        plot_quaternions(t, est, ref[:-1])
    with pytest.raises(ValueError, match="t_s"):
        plot_quaternions(t[:-1], est)
    with pytest.raises(ValueError, match="quat"):
        plot_euler(t, est[:, :3])
    with pytest.raises(ValueError, match="frame"):
        plot_euler(t, est, frame="XYZ")


# --------------------------------------------------------------------------------------------
# plot_euler (Figs. 10–11)
# --------------------------------------------------------------------------------------------


def test_euler_errors_wrap_to_180():
    # estimate yaw 179°, reference −179°: the error is −2°, not 358°; roll ±170° likewise
    est = coahrs.quat_from_euler(np.array([[170.0, 10.0, 179.0], [-5.0, 0.0, -179.5], [0.0, 0.0, 90.0]]))
    ref = coahrs.quat_from_euler(np.array([[-170.0, 12.0, -179.0], [5.0, 0.0, 179.5], [0.0, 0.0, 90.0]]))
    fig = plot_euler([0.0, 1.0, 2.0], est, ref, frame="NED")
    roll = _line(fig, "error-roll").get_ydata()
    pitch = _line(fig, "error-pitch").get_ydata()
    yaw = _line(fig, "error-yaw").get_ydata()
    np.testing.assert_allclose(roll, [-20.0, -10.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(pitch, [-2.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(yaw, [-2.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(euler_errors_deg(est, ref)[:, 2], [-2.0, 1.0, 0.0], atol=1e-9)


def test_euler_figure_on_real_data(real):
    rec, quat, t = real
    fig = plot_euler(t, quat, rec.reference, frame="ENU")
    assert len(fig.axes) == 6
    expected = euler_errors_deg(quat, rec.reference)
    for k, a in enumerate(("roll", "pitch", "yaw")):
        err = _line(fig, f"error-{a}").get_ydata()
        assert err.shape == (len(rec),)                      # one error per sample
        fin = err[np.isfinite(err)]
        assert fin.size > 0.9 * len(rec)
        assert np.all((fin >= -180.0) & (fin < 180.0))
        np.testing.assert_allclose(err, expected[:, k], equal_nan=True)
        est = _line(fig, f"estimate-{a}").get_ydata()        # angles, wraps broken by NaN
        assert np.nanmax(np.abs(np.diff(est))) <= 180.0
    gap = np.isnan(rec.reference).any(axis=1)
    assert np.all(np.isnan(_line(fig, "error-yaw").get_ydata()[gap]))
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "roll (°)" in labels and "Δyaw (°)" in labels
    assert "ENU" in fig.get_suptitle()
    _render(fig)


def test_euler_figure_without_reference():
    t, est, _ = _synthetic()
    fig = plot_euler(t, est, frame="ENU")
    assert len(fig.axes) == 3
    assert len(_lines(fig, "estimate-")) == 3
    assert _lines(fig, "error-") == []
    _render(fig)


# --------------------------------------------------------------------------------------------
# plot_sensors
# --------------------------------------------------------------------------------------------


def test_sensor_figure(real):
    rec, _, _ = real
    fig = plot_sensors(rec)
    assert len(fig.axes) == 3
    for key in ("gyr", "acc", "mag"):
        assert len(_lines(fig, f"{key}-")) == 3
    np.testing.assert_array_equal(_line(fig, "acc-z").get_ydata(), rec.acc[:, 2])
    np.testing.assert_allclose(_line(fig, "gyr-x").get_xdata()[-1], (len(rec) - 1) / rec.rate_hz)
    labels = " ".join(ax.get_ylabel() for ax in fig.axes)
    assert "rad/s" in labels and "m/s²" in labels
    six = Recording(gyr=rec.gyr[:100], acc=rec.acc[:100], mag=None, rate_hz=rec.rate_hz)
    fig = plot_sensors(six)
    assert len(fig.axes) == 2
    _render(fig)


# --------------------------------------------------------------------------------------------
# plot_bode / bode_data (eqs. 18–21)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("params", [{}, {"k_lin": 1.0, "lma_lambda": 0.1, "inclination_deg": 45.0},
                                    {"k_sat": 0.01, "boundary_layer": 0.002, "mag_weight": 0.5}])
def test_bode_complementary_and_crossover(params):
    d = bode_data(**params)
    lg_kw = dict(params)
    gains = coahrs.loop_gains(**lg_kw)
    f = d["frequency_hz"]
    assert f.ndim == 1 and np.all(np.diff(f) > 0)
    assert list(d["axes"]) == ["heading", "tilt_1", "tilt_2"]
    for i, ax in enumerate(d["axes"].values()):
        # eq. 20: F1 + F2 = 1 as complex numbers, at every frequency
        np.testing.assert_allclose(ax["f1"] + ax["f2"], 1.0, atol=1e-12)
        np.testing.assert_allclose(ax["f1_mag"], np.abs(ax["f1"]))
        # crossover = k_lin·G / 2π
        fc = ax["crossover_hz"]
        assert fc == pytest.approx(gains.k_linear_rad_s[i] / (2 * math.pi), rel=1e-12)
        assert ax["crossover_inside_layer_hz"] == pytest.approx(gains.k_rad_s[i] / (2 * math.pi), rel=1e-12)
        assert f[0] < fc < f[-1]
        at = bode_data(frequency_hz=[fc], **params)["axes"][list(d["axes"])[i]]
        assert at["f1_mag"][0] == pytest.approx(1 / math.sqrt(2), rel=1e-12)
        assert at["f2_mag"][0] == pytest.approx(1 / math.sqrt(2), rel=1e-12)
        assert at["f1_phase_deg"][0] == pytest.approx(-45.0, abs=1e-9)
        assert at["f2_phase_deg"][0] == pytest.approx(45.0, abs=1e-9)
        # low-pass / high-pass
        assert ax["f1_mag"][0] > 0.99 and ax["f1_mag"][-1] < 0.02
        assert ax["f2_mag"][0] < 0.02 and ax["f2_mag"][-1] > 0.99


def test_bode_figure_marks_the_crossover():
    d = bode_data()
    fig = plot_bode()
    mag, phase = fig.axes[0], fig.axes[1]
    assert mag.get_xscale() == "log" and phase.get_xscale() == "log"
    assert "Hz" in phase.get_xlabel()
    assert "dB" in mag.get_ylabel() and "°" in phase.get_ylabel()
    legend = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legend
    texts = " | ".join(t.get_text() for lg in legend for t in lg.get_texts())
    for name, ax in d["axes"].items():
        fc = ax["crossover_hz"]
        assert f"{fc:.4g} Hz" in texts
        marks = [ln for a in fig.axes for ln in a.get_lines() if ln.get_gid() == f"crossover-{name}"]
        assert marks
        for ln in marks:
            assert np.allclose(ln.get_xdata(), fc)
        f1 = _line(fig, f"f1-{name}")
        np.testing.assert_allclose(f1.get_ydata(), ax["f1_db"])
        _line(fig, f"f2-{name}")
        _line(fig, f"crossover-inside-{name}")
    _render(fig)


def test_bode_without_magnetometer_has_no_heading_correction():
    d = bode_data(with_mag=False)
    h = d["axes"]["heading"]
    assert h["k_rad_s"] == 0.0 and h["crossover_hz"] == 0.0
    np.testing.assert_allclose(h["f2_mag"], 1.0)
    assert d["axes"]["tilt_1"]["crossover_hz"] > 0
    fig = plot_bode(with_mag=False)
    texts = " ".join(t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())
    assert "no correction" in texts
    _render(fig)


def test_bode_rejects_unknown_parameters():
    with pytest.raises(ValueError, match="unknown parameter"):
        bode_data(k_foo=1.0)
    with pytest.raises(ValueError, match="frequency_hz"):
        bode_data(frequency_hz=[0.0, 1.0])


# --------------------------------------------------------------------------------------------
# save_figure
# --------------------------------------------------------------------------------------------


def test_save_figure_png_svg_and_atomic(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    fig.add_subplot().plot([0, 1, 2], [0, 1, 0])
    png = save_figure(fig, tmp_path / "q.png")
    assert png.read_bytes().startswith(PNG_MAGIC)
    svg = tmp_path / "q.SVG"
    save_figure(fig, svg)
    assert svg.read_bytes().startswith(b"<?xml") and b"<svg" in svg.read_bytes()[:2000]
    # overwrite in place
    before = png.read_bytes()
    save_figure(fig, png, dpi=50)
    assert png.read_bytes().startswith(PNG_MAGIC) and png.read_bytes() != before
    for bad in ("q.jpg", "q.pdf", "q", "q.png.txt"):
        with pytest.raises(ValueError, match=r"\.png or \.svg"):
            save_figure(fig, tmp_path / bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.SVG", "q.png"]     # no temp files left


def test_save_figure_failure_leaves_the_old_file(tmp_path):
    class Broken:
        def savefig(self, fh, **kw):
            fh.write(b"partial")
            raise RuntimeError("render failed")

    target = tmp_path / "x.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        save_figure(Broken(), target)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]


# --------------------------------------------------------------------------------------------
# write_report (static checks; the browser test runs its JavaScript)
# --------------------------------------------------------------------------------------------

EVALUATION = {
    "total_rmse_deg": 4.761234,
    "heading_rmse_deg": 3.912345,
    "inclination_rmse_deg": 2.523456,
    "euler_rmse_deg": {"roll": 1.234567, "pitch": 0.9876543, "yaw": 12.34567},
    "quat_component_rms": [0.0123456, 0.0234567, 0.00345678, 0.0456789],
    "quat_component_max_abs": [0.111111, 0.222222, 0.0333333, 0.444444],
    "convergence_time_s": None,
    "n_samples": 9569,
}


def _embedded(html, element_id):
    m = re.search(rf'<script type="application/json" id="{element_id}">(.*?)</script>', html, re.S)
    assert m, element_id
    return json.loads(m.group(1))


def _external_refs(html):
    """src=/href=/url() values that are not data: URIs or in-page anchors."""
    values = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]*)""", html, re.I)
    values += re.findall(r"""url\(\s*["']?([^"')]*)""", html, re.I)
    return [v for v in values if not (v.startswith("data:") or v.startswith("#"))]


@pytest.fixture(scope="module")
def real_report(real, tmp_path_factory):
    rec, quat, t = real
    path = tmp_path_factory.mktemp("report") / "report.html"
    out = write_report(path, quat=quat, frame="ENU", rec=rec, evaluation=EVALUATION, max_frames=500,
                       title="Trial 07 <excerpt>")
    return out, out.read_text(encoding="utf-8")


def test_report_is_self_contained(real_report):
    path, html = real_report
    assert html.startswith("<!DOCTYPE html>")
    assert _external_refs(html) == []
    assert "http://" not in html and "https://" not in html
    assert "@import" not in html
    assert not re.search(r"<script[^>]+src=", html, re.I)
    assert not re.search(r"<link[^>]+stylesheet", html, re.I)
    # figures are embedded: quaternions, Euler angles, raw sensors
    assert html.count('src="data:image/png;base64,') == 3
    assert "Trial 07 &lt;excerpt&gt;" in html                 # title escaped
    assert "<canvas" in html and 'type="range"' in html and 'id="coahrs-play"' in html
    assert [p.name for p in path.parent.iterdir()] == ["report.html"]     # written atomically


def test_report_summary_and_table(real_report, real):
    rec, _, _ = real
    _, html = real_report
    assert "17142" in html and "285.714 Hz" in html and "ENU" in html
    assert "59.997 s" in html or "60.00" in html
    for value in (4.761234, 3.912345, 2.523456, 1.234567, 0.9876543, 12.34567, 9569,
                  *EVALUATION["quat_component_rms"], *EVALUATION["quat_component_max_abs"]):
        assert f">{format_value(value)}<" in html, value
    assert ">4.761<" in html and ">0.01235<" in html and ">9569<" in html
    assert "roll RMSE" in html and "heading RMSE" in html and "convergence time" in html
    assert ">never<" in html                                # convergence_time_s None
    assert _embedded(html, "coahrs-evaluation")["total_rmse_deg"] == pytest.approx(4.761234)


def test_report_embeds_at_most_max_frames(real_report, real):
    rec, quat, t = real
    _, html = real_report
    d = _embedded(html, "coahrs-data")
    assert len(d["q"]) <= 500 and len(d["q"]) >= 490
    assert len(d["t"]) == len(d["q"]) == len(d["euler"]) == len(d["ref"]) == len(d["index"])
    assert d["index"][0] == 0 and d["index"][-1] == len(rec) - 1
    assert d["frame"] == "ENU" and d["time_unit"] == "s"
    i = d["index"][len(d["index"]) // 2]
    np.testing.assert_allclose(d["q"][len(d["index"]) // 2], quat[i] / np.linalg.norm(quat[i]), atol=1e-6)
    assert d["t"][len(d["index"]) // 2] == pytest.approx(t[i], abs=1e-6)
    assert d["ref"][0] is None                               # the reference starts with NaN rows
    assert any(r is not None for r in d["ref"])
    assert 'max="%d"' % (len(d["q"]) - 1) in html


def test_report_minimal_and_options(tmp_path):
    t, est, ref = _synthetic(3000)
    # nothing but quaternions: no time base, no reference, no evaluation
    p = write_report(tmp_path / "a.html", quat=est, frame="NED")
    html = p.read_text(encoding="utf-8")
    d = _embedded(html, "coahrs-data")
    assert len(d["q"]) == 2000 and d["ref"] is None and d["time_unit"] == "sample"
    assert "No evaluation" in html and _external_refs(html) == []
    assert html.count("data:image/png;base64,") == 2          # no raw-sensor figure without rec
    # times, reference with NaN rows, an evaluation object with as_dict()

    class Ev:
        def as_dict(self):
            return {"total_rmse_deg": 1.5, "euler_rmse_deg": {"roll": 0.25, "pitch": 0.5, "yaw": float("nan")}}

    ref[:100] = np.nan
    p = write_report(tmp_path / "b.html", quat=est, frame="NED", t_s=t, reference=ref, evaluation=Ev(),
                     max_frames=10, figures=False)
    html = p.read_text(encoding="utf-8")
    assert "data:image/png" not in html and "left out" in html
    d = _embedded(html, "coahrs-data")
    assert len(d["q"]) == 10 and d["ref"][0] is None and d["ref"][-1] is not None
    assert ">1.500<" in html and ">n/a<" in html and "50 Hz" in html
    with pytest.raises(TypeError, match="evaluation"):
        write_report(tmp_path / "c.html", quat=est, frame="NED", evaluation=[1, 2])
    with pytest.raises(ValueError, match="max_frames"):
        write_report(tmp_path / "c.html", quat=est, frame="NED", max_frames=0)
    with pytest.raises(ValueError, match="reference"):
        write_report(tmp_path / "c.html", quat=est, frame="NED", reference=ref[:-1])
    with pytest.raises(ValueError, match="frame"):
        write_report(tmp_path / "c.html", quat=est, frame="XYZ")
    assert not (tmp_path / "c.html").exists()


def test_report_converts_the_recording_reference_to_the_frame(tmp_path, real):
    rec, quat, _ = real
    sl = slice(2000, 2300)                                   # past the NaN rows at the start
    small = Recording(gyr=rec.gyr[sl], acc=rec.acc[sl], mag=rec.mag[sl], rate_hz=rec.rate_hz,
                      reference=rec.reference[sl], reference_frame="ENU", name="small")
    q_ned = coahrs.estimate(small.gyr, small.acc, small.mag, rate_hz=small.rate_hz, frame="NED", variant="paper")
    p = write_report(tmp_path / "r.html", quat=q_ned, frame="NED", rec=small, figures=False)
    html = p.read_text(encoding="utf-8")
    assert "converted from ENU" in html
    d = _embedded(html, "coahrs-data")
    assert d["frame"] == "NED" and all(r is not None for r in d["ref"])
    ref_ned = coahrs.change_frame(small.reference, "ENU", "NED")
    for j in (0, 150, 299):
        assert abs(abs(np.dot(d["ref"][j], ref_ned[d["index"][j]])) - 1.0) < 1e-5
    # and the estimate agrees with it in NED (same attitude, not a frame apart)
    assert abs(np.dot(d["q"][-1], d["ref"][-1])) > 0.99
