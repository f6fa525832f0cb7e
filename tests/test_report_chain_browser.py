"""The chain report in a real browser (headless Chromium driven by Playwright, as
test_report_browser.py, whose ``Page`` and ``browser_context`` it uses; skipped the same way): the
slider moves every segment's drawn end to where its quaternions put it, the numbers shown are the
data's, the charts' cursors follow, a click on a chart and play move the time."""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from test_report_browser import Page, browser_context  # noqa: F401  (the fixture, shared)

from coahrs.body.model_file import load_model
from coahrs.body.sim_chain import simulate_chain
from coahrs.report_chain import segment_positions, write_chain_report

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "models"
LENGTHS = {"thigh": 0.45, "shank": 0.42, "foot": 0.2}
N_FRAMES = 200


@pytest.fixture(scope="module")
def leg(tmp_path_factory):
    """A leg walking for 10 s at 100 Hz (1001 samples, 200 drawn); the reference: the truth 0.3 s later."""
    rec = simulate_chain(load_model(EXAMPLES / "leg.toml"), 10.0, 100.0, movement="gait", seed=3, sensor=None,
                         segment_length_m=LENGTHS)
    quats = {s: tr.quat for s, tr in rec.segments.items()}
    ref = {s: np.roll(q, -30, axis=0) for s, q in quats.items()}
    path = write_chain_report(tmp_path_factory.mktemp("chain") / "leg.html", rec.model, rec.t_s, quats,
                              rec.joint_angles_deg, lengths_m=LENGTHS, reference=ref, max_frames=N_FRAMES)
    return rec, quats, ref, path


def state(p):
    return p.page.eval_on_selector(
        "#coahrs-canvas",
        "c => ({frame: Number(c.dataset.frame), ends: JSON.parse(c.dataset.ends), "
        "       refEnds: JSON.parse(c.dataset.refEnds), pixels: c.toDataURL('image/png'),"
        "       cursor: Number(document.getElementById('coahrs-cursor-0').getAttribute('x1'))})")


def test_slider_moves_the_segments_to_their_quaternions(browser_context, leg):  # noqa: F811
    rec, quats, ref, path = leg
    ends = {s: e for s, (_, e) in segment_positions(rec.model, quats, LENGTHS).items()}
    ref_ends = {s: e for s, (_, e) in segment_positions(rec.model, ref, LENGTHS).items()}
    p = Page(browser_context, path)
    try:
        assert p.page.evaluate("window.coahrsView.nFrames") == N_FRAMES
        index = p.page.evaluate("window.coahrsView.data.index")
        shots = []
        for frame in (0, 77, N_FRAMES - 1):
            p.page.locator("#coahrs-slider").fill(str(frame))
            s = state(p)
            assert s["frame"] == frame
            i = index[frame]
            for seg in rec.model.order():
                np.testing.assert_allclose(s["ends"][seg], ends[seg][i], atol=2e-5)       # m
                np.testing.assert_allclose(s["refEnds"][seg], ref_ends[seg][i], atol=2e-5)
            shots.append(s["pixels"])
            # the angles shown are the data's, one decimal
            for k, j in enumerate(j.name for j in rec.model.joints):
                for a in range(rec.joint_angles_deg[j].shape[1]):
                    shown = p.page.text_content(f"#coahrs-angle-{k}-{a}")
                    assert shown.endswith("°") and len(shown.split(".")[1]) == 2
                    assert float(shown[:-1]) == pytest.approx(rec.joint_angles_deg[j][i, a], abs=0.05 + 5e-4)
        assert len(set(shots)) == 3
        # the cursor of the first chart is at the frame's time on the chart's axis
        chart = p.page.locator("#coahrs-chart-0")
        t0, t1, x0, x1 = (float(chart.get_attribute(a)) for a in ("data-t0", "data-t1", "data-x0", "data-x1"))
        assert state(p)["cursor"] == pytest.approx(x0 + (rec.t_s[index[-1]] - t0) / (t1 - t0) * (x1 - x0), abs=0.01)
        p.page.locator("#coahrs-slider").fill("0")
        assert state(p)["cursor"] == pytest.approx(x0, abs=0.01)
        p.check_clean()
    finally:
        p.close()


def test_chart_click_play_and_drag(browser_context, leg, tmp_path):  # noqa: F811
    rec, _, _, path = leg
    p = Page(browser_context, path)
    try:
        # a click halfway along the knee's time axis picks the frame nearest the middle of the recording
        chart = p.page.locator("#coahrs-chart-0")
        box = chart.bounding_box()
        x0, x1 = float(chart.get_attribute("data-x0")), float(chart.get_attribute("data-x1"))
        scale = box["width"] / 560.0
        chart.click(position={"x": 0.5 * (x0 + x1) * scale, "y": 0.5 * box["height"]})
        t = p.page.evaluate("window.coahrsView.data.t")
        frame = state(p)["frame"]
        assert abs(t[frame] - 0.5 * (rec.t_s[0] + rec.t_s[-1])) <= 0.5 * np.max(np.diff(t)) + 1e-9
        assert p.page.locator("#coahrs-slider").input_value() == str(frame)
        # play moves the time on, pause stops it
        p.page.click("#coahrs-play")
        p.page.wait_for_function(f"Number(document.getElementById('coahrs-canvas').dataset.frame) > {frame + 3}",
                                 timeout=5_000)
        p.page.click("#coahrs-play")
        assert not p.page.evaluate("window.coahrsView.isPlaying()")
        # dragging turns the camera: the picture changes, the frame and the segments' ends do not
        before = state(p)
        p.page.locator("#coahrs-canvas").scroll_into_view_if_needed()    # the chart click scrolled down
        cbox = p.page.locator("#coahrs-canvas").bounding_box()
        p.page.mouse.move(cbox["x"] + 300, cbox["y"] + 200)
        p.page.mouse.down()
        p.page.mouse.move(cbox["x"] + 380, cbox["y"] + 230, steps=4)
        p.page.mouse.up()
        after = state(p)
        assert after["frame"] == before["frame"] and after["ends"] == before["ends"]
        assert after["pixels"] != before["pixels"]
        shot = tmp_path / "chain_report_screenshot.png"
        p.page.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 20_000
        artifacts = os.environ.get("COAHRS_ARTIFACTS")
        if artifacts:
            Path(artifacts).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(shot, Path(artifacts) / shot.name)
        p.check_clean()
    finally:
        p.close()


def test_chain_at_matches_the_drawn_ends(browser_context, leg):  # noqa: F811
    """The test hook's chainAt(i) is what the canvas reports, and child origins are parent ends."""
    rec, _, _, path = leg
    p = Page(browser_context, path)
    try:
        p.page.evaluate("window.coahrsView.setFrame(120)")
        hook = p.page.evaluate("window.coahrsView.chainAt(120)")
        drawn = state(p)["ends"]
        for seg in rec.model.order():
            np.testing.assert_allclose(hook["end"][seg], drawn[seg], atol=1e-6)
            j = rec.model.parent_joint(seg)
            expect = [0, 0, 0] if j is None else hook["end"][j.parent]
            np.testing.assert_allclose(hook["origin"][seg], expect, atol=1e-12)
        assert json.dumps(hook)                                     # plain data
        p.check_clean()
    finally:
        p.close()
