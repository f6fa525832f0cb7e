"""The HTML report in a real browser: headless Chromium driven by Playwright.

Needs the Python package ``playwright`` (its driver ships with it; no ``playwright install``) and
Debian's Chromium at ``/usr/bin/chromium`` (``apt-get install chromium``), or another Chromium
named by ``$COAHRS_CHROMIUM``; skipped with the reason when either is missing.  A screenshot of
the page is written to the test's tmp_path and, when ``$COAHRS_ARTIFACTS`` is set, copied there.
"""

import base64
import os
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

sync_api = pytest.importorskip(
    "playwright.sync_api",
    reason="the browser test needs the Python package playwright (pip install playwright)")

CHROMIUM = os.environ.get("COAHRS_CHROMIUM", "/usr/bin/chromium")
if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
    pytest.skip(f"the browser test needs Chromium at {CHROMIUM} (Debian: apt-get install chromium; "
                f"or set COAHRS_CHROMIUM)", allow_module_level=True)

import coahrs  # noqa: E402
from coahrs.io import example_recording  # noqa: E402
from coahrs.report import write_report  # noqa: E402

# No network on CI machines: without these Chromium keeps trying (and logging) connections.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EVALUATION = {"total_rmse_deg": 2.58, "heading_rmse_deg": 2.06, "inclination_rmse_deg": 1.56,
              "euler_rmse_deg": {"roll": 1.91, "pitch": 0.88, "yaw": 2.64},
              "quat_component_rms": [0.0116, 0.0115, 0.0060, 0.0142],
              "quat_component_max_abs": [0.0364, 0.0447, 0.0181, 0.0476],
              "convergence_time_s": None, "n_samples": 9569}


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """The example recording's full report, and two small ones (no figures: quicker) without
    reference and with a reference that starts with NaN rows."""
    folder = tmp_path_factory.mktemp("reports")
    rec = example_recording()
    quat = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="paper")
    full = write_report(folder / "example.html", quat=quat, frame="ENU", rec=rec, evaluation=EVALUATION)
    n = 400
    bare = write_report(folder / "bare.html", quat=quat[2000:2000 + n], frame="ENU", max_frames=300,
                        figures=False)
    nanref = np.full((n, 4), np.nan)
    nanref[200:] = rec.reference[2200:2000 + n]
    gappy = write_report(folder / "gappy.html", quat=quat[2000:2000 + n], frame="ENU", reference=nanref,
                         rate_hz=rec.rate_hz, figures=False)
    return {"full": full, "bare": bare, "gappy": gappy}


@pytest.fixture(scope="module")
def browser_context(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")        # a fresh user-data-dir
    with sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1280, "height": 900}, device_scale_factor=1)
        try:
            yield ctx
        finally:
            ctx.close()


class Page:
    """A page with every console message, page error and request recorded."""

    def __init__(self, ctx, path):
        self.page = ctx.new_page()
        self.console, self.errors, self.requests = [], [], []
        self.page.on("console", lambda m: self.console.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(Path(path).resolve().as_uri())
        self.page.wait_for_function("window.coahrsView !== undefined", timeout=10_000)

    def state(self):
        return self.page.eval_on_selector(
            "#coahrs-canvas",
            "c => ({frame: c.dataset.frame, quat: c.dataset.quat, ref: c.dataset.refQuat, "
            "       pixels: c.toDataURL('image/png'), time: document.getElementById('coahrs-time').textContent,"
            "       slider: document.getElementById('coahrs-slider').value})")

    def check_clean(self):
        bad = [m for m in self.console if m[0] in ("error", "warning", "assert")]
        assert bad == [], bad
        assert self.errors == [], self.errors
        external = [u for u in self.requests if not (u.startswith("file:") or u.startswith("data:"))]
        assert external == [], external

    def close(self):
        self.page.close()


def _png_size(data: bytes):
    assert data[:8] == PNG_MAGIC
    return struct.unpack(">II", data[16:24])


def test_view_follows_the_slider(browser_context, reports, tmp_path):
    p = Page(browser_context, reports["full"])
    try:
        n = p.page.evaluate("window.coahrsView.nFrames")
        assert n == 2000
        s0 = p.state()
        assert s0["frame"] == "0" and s0["ref"] == "null"       # the reference starts with NaN rows
        assert len(eval_json(s0["quat"])) == 4
        slider = p.page.locator("#coahrs-slider")
        slider.fill("700")
        s1 = p.state()
        slider.fill("1600")
        s2 = p.state()
        assert (s1["frame"], s2["frame"]) == ("700", "1600")
        assert len({s0["quat"], s1["quat"], s2["quat"]}) == 3
        assert len({s0["pixels"], s1["pixels"], s2["pixels"]}) == 3
        assert s1["time"] != s2["time"] and "t = " in s2["time"]
        assert eval_json(s2["ref"]) is not None                  # reference there, drawn too
        # the keyboard moves it as well
        slider.focus()
        p.page.keyboard.press("ArrowRight")
        assert p.state()["frame"] == "1601"
        # the test hook
        assert p.page.evaluate("window.coahrsView.setFrame(5)") == 5
        s3 = p.state()
        assert s3["frame"] == "5" and s3["slider"] == "5" and s3["quat"] != s2["quat"]
        assert p.page.evaluate("window.coahrsView.setFrame(1e9)") == n - 1      # clamped
        # the readout shows angles for estimate, reference and error
        for cell in ("#coahrs-est-2", "#coahrs-ref-2", "#coahrs-err-2"):
            assert p.page.text_content(cell).endswith("°")
        p.check_clean()
    finally:
        p.close()


def eval_json(text):
    import json

    return json.loads(text)


def test_play_button_animates(browser_context, reports):
    p = Page(browser_context, reports["full"])
    try:
        p.page.evaluate("window.coahrsView.setFrame(900)")
        p.page.click("#coahrs-play")
        assert p.page.evaluate("window.coahrsView.isPlaying()")
        p.page.wait_for_function("Number(document.getElementById('coahrs-canvas').dataset.frame) > 905",
                                 timeout=5_000)
        p.page.click("#coahrs-play")
        assert not p.page.evaluate("window.coahrsView.isPlaying()")
        f = p.state()["frame"]
        p.page.wait_for_timeout(300)
        assert p.state()["frame"] == f                             # paused: stays
        # orbit the camera by dragging: the picture changes, the frame does not
        before = p.state()
        box = p.page.locator("#coahrs-canvas").bounding_box()
        p.page.mouse.move(box["x"] + 300, box["y"] + 200)
        p.page.mouse.down()
        p.page.mouse.move(box["x"] + 380, box["y"] + 230, steps=4)
        p.page.mouse.up()
        after = p.state()
        assert after["frame"] == before["frame"] and after["pixels"] != before["pixels"]
        p.check_clean()
    finally:
        p.close()


@pytest.mark.parametrize("which", ["bare", "gappy"])
def test_without_reference_or_with_gaps(browser_context, reports, which):
    p = Page(browser_context, reports[which])
    try:
        n = p.page.evaluate("window.coahrsView.nFrames")
        s0 = p.state()
        p.page.locator("#coahrs-slider").fill(str(n - 1))
        s1 = p.state()
        assert s1["frame"] == str(n - 1)
        assert s0["quat"] != s1["quat"] and s0["pixels"] != s1["pixels"]
        if which == "bare":
            assert s0["ref"] == "null" and s1["ref"] == "null"
            assert p.page.locator("#coahrs-ref-0").count() == 0
            assert "sample" in s1["time"]                          # no time base given
        else:
            assert s0["ref"] == "null" and s1["ref"] != "null"
            assert p.page.text_content("#coahrs-err-0") != "—"
            p.page.evaluate("window.coahrsView.setFrame(0)")
            assert p.page.text_content("#coahrs-err-0") == "—"
        p.check_clean()
    finally:
        p.close()


def test_screenshot(browser_context, reports, tmp_path):
    p = Page(browser_context, reports["full"])
    try:
        p.page.evaluate("window.coahrsView.setFrame(1900)")
        shot = tmp_path / "report_screenshot.png"
        p.page.screenshot(path=str(shot), full_page=True)
        data = shot.read_bytes()
        w, h = _png_size(data)
        assert w >= 1000 and h >= 1500                            # the whole page: view, table, figures
        assert len(data) > 100_000
        # the canvas itself is not blank: many distinct colours
        url = p.state()["pixels"]
        canvas_png = base64.b64decode(url.split(",", 1)[1])
        assert _png_size(canvas_png)[0] >= 600
        n_colours = p.page.evaluate(
            "(() => { const c = document.getElementById('coahrs-canvas');"
            "  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
            "  const s = new Set(); for (let i = 0; i < d.length; i += 16) s.add(d[i] << 16 | d[i+1] << 8 | d[i+2]);"
            "  return s.size; })()")
        assert n_colours > 50
        p.check_clean()
        artifacts = os.environ.get("COAHRS_ARTIFACTS")
        if artifacts:
            Path(artifacts).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(shot, Path(artifacts) / shot.name)
    finally:
        p.close()
