"""The chain report (coahrs.report_chain): a self-contained page whose embedded data are the
segments' orientations and joint angles to the stated rounding, with the simulator's geometry, and
the ranges of motion of every sample.  The page in a browser: test_report_chain_browser.py."""

import html
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from coahrs.body.model import BodyModel, Segment
from coahrs.body.model_file import load_model
from coahrs.body.sim_chain import simulate_chain
from coahrs.report import format_value
from coahrs.report_chain import (DEFAULT_LENGTH_M, range_of_motion_rows, render_chain_report, segment_lengths,
                                 segment_positions, write_chain_report)

HAVE_TOML = any(importlib.util.find_spec(m) is not None for m in ("tomllib", "tomli"))
pytestmark = pytest.mark.skipif(not HAVE_TOML, reason="reading TOML needs Python 3.11 (tomllib) or tomli")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "models"
LENGTHS = {"knee": {"thigh": 0.45, "shank": 0.42}, "arm": 0.3, "leg": {"thigh": 0.45, "shank": 0.42, "foot": 0.2}}
MOVEMENT = {"knee": "gait", "arm": "reach", "leg": "gait"}


def session(name, duration_s=6.0, rate_hz=50.0):
    model = load_model(EXAMPLES / f"{name}.toml")
    return simulate_chain(model, duration_s, rate_hz, movement=MOVEMENT[name], seed=7, sensor=None,
                          segment_length_m=LENGTHS[name])


def page_data(text):
    m = re.search(r'<script type="application/json" id="coahrs-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


@pytest.fixture(scope="module", params=["knee", "arm", "leg"])
def chain(request):
    rec = session(request.param)
    quats = {s: tr.quat for s, tr in rec.segments.items()}
    text = render_chain_report(rec.model, rec.t_s, quats, rec.joint_angles_deg, lengths_m=LENGTHS[request.param],
                               max_frames=200)
    return request.param, rec, quats, text


def test_page_is_self_contained(chain):
    _, _, _, text = chain
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert "http://" not in text and "https://" not in text
    assert not re.search(r'<(script|link|img)[^>]+(src|href)="(?!data:)', text)


def test_embedded_orientations_decode_within_rounding(chain):
    _, rec, quats, text = chain
    d = page_data(text)
    idx = np.asarray(d["index"])
    assert len(idx) == 200 and idx[0] == 0 and idx[-1] == len(rec) - 1       # downsampled, ends kept
    assert np.all(np.diff(idx) > 0)
    np.testing.assert_allclose(d["t"], rec.t_s[idx], atol=5e-7)
    assert d["order"] == list(rec.model.order())
    for s, q in quats.items():
        np.testing.assert_allclose(np.asarray(d["q"][s]), q[idx], atol=5e-7 + 1e-12)   # 6 decimals
    for k, entry in enumerate(d["angles"]):
        j = rec.model.joints[k].name
        assert entry["joint"] == j
        assert entry["names"] == list(rec.model.joint(j).angle_convention().angle_names)
        np.testing.assert_allclose(np.asarray(entry["values"]), rec.joint_angles_deg[j][idx], atol=5e-4 + 1e-9)


def test_geometry_is_the_simulators(chain):
    """A segment's origin is where the simulator puts it (from the root's), so bones join at the joints."""
    name, rec, quats, _ = chain
    pos = segment_positions(rec.model, quats, LENGTHS[name])
    length = segment_lengths(rec.model, LENGTHS[name])
    root = rec.segments[rec.model.root].pos
    for s, (origin, end) in pos.items():
        np.testing.assert_allclose(origin, rec.segments[s].pos - root, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(end - origin, axis=1), length[s], rtol=1e-12)


def test_range_of_motion_rows_are_numpys(chain):
    _, rec, _, text = chain
    angles = [(j, rec.model.joint(j).angle_convention().angle_names, a) for j, a in rec.joint_angles_deg.items()]
    rows = range_of_motion_rows(angles)
    expect = [(j, name, a[:, k].min(), a[:, k].max()) for j, names, a in angles for k, name in enumerate(names)]
    assert [(r["joint"], r["angle"]) for r in rows] == [e[:2] for e in expect]
    for r, (_, _, lo, hi) in zip(rows, expect):
        assert (r["min_deg"], r["max_deg"], r["range_deg"]) == (lo, hi, hi - lo)
    table = text[text.index('id="coahrs-rom-table"'):]
    cells = re.findall(r'<td class="num">([^<]*)</td>', table[:table.index("</table>")])
    assert cells == [html.escape(format_value(r[k])) for r in rows for k in ("min_deg", "max_deg", "range_deg")]
    # over every sample, not only the embedded ones
    d = page_data(text)
    assert [row["max_deg"] for row in d["rom"]] == [r["max_deg"] for r in rows]


def test_reference_ghost_and_missing_rows():
    rec = session("leg", 2.0)
    quats = {s: tr.quat.copy() for s, tr in rec.segments.items()}
    quats["shank"][10:20] = np.nan                   # the shank lost for a while: foot not drawn either
    angles = dict(rec.joint_angles_deg)
    angles["ankle"] = angles["ankle"].copy()
    angles["ankle"][5, 1] = np.nan
    ref = {s: tr.quat for s, tr in rec.segments.items()}
    text = render_chain_report(rec.model, rec.t_s, quats, angles, reference=ref, frame="ENU")
    d = page_data(text)
    assert d["q"]["shank"][15] is None and d["q"]["foot"][15] is not None
    assert d["ref"]["shank"][15] is not None
    assert d["angles"][1]["values"][5][1] is None and d["angles"][1]["values"][5][0] is not None
    pos = segment_positions(rec.model, quats)
    assert np.all(np.isnan(pos["foot"][0][15])) and np.all(np.isnan(pos["foot"][1][15]))
    assert np.all(np.isfinite(pos["thigh"][1][15]))
    rom = range_of_motion_rows([("ankle", ("a", "b", "c"), angles["ankle"])])
    assert rom[1]["max_deg"] == np.nanmax(angles["ankle"][:, 1])


def test_defaults_and_named_angles():
    rec = session("knee", 1.0)
    quats = {s: tr.quat for s, tr in rec.segments.items()}
    assert segment_lengths(rec.model) == {"thigh": DEFAULT_LENGTH_M, "shank": DEFAULT_LENGTH_M}
    assert segment_lengths(rec.model, {"shank": 0.5}) == {"thigh": DEFAULT_LENGTH_M, "shank": 0.5}
    own = BodyModel((Segment("thigh", "thigh_imu", length_m=0.45),) + rec.model.segments[1:], rec.model.joints)
    assert segment_lengths(own) == {"thigh": 0.45, "shank": DEFAULT_LENGTH_M}       # the model's, where it has one
    assert segment_lengths(own, {"shank": 0.5}) == {"thigh": 0.45, "shank": 0.5}
    assert segment_lengths(own, 0.3) == {"thigh": 0.3, "shank": 0.3}
    text = render_chain_report(rec.model, None, quats, {"knee": (["flexion"], rec.joint_angles_deg["knee"][:, 0])})
    d = page_data(text)
    assert d["time_unit"] == "sample" and d["angles"][0]["names"] == ["flexion"]
    assert "No joint angles" in render_chain_report(rec.model, rec.t_s, quats)


def test_bad_input_names_the_argument():
    rec = session("leg", 1.0)
    quats = {s: tr.quat for s, tr in rec.segments.items()}
    with pytest.raises(ValueError, match="no quaternions for segment 'foot'"):
        render_chain_report(rec.model, rec.t_s, {k: v for k, v in quats.items() if k != "foot"})
    with pytest.raises(ValueError, match="'hand', not segments"):
        render_chain_report(rec.model, rec.t_s, {**quats, "hand": quats["foot"]})
    with pytest.raises(ValueError, match=r"segment_quats\['shank'\] has 10 rows"):
        render_chain_report(rec.model, rec.t_s, {**quats, "shank": quats["shank"][:10]})
    with pytest.raises(ValueError, match="t_s must be"):
        render_chain_report(rec.model, rec.t_s[:-1], quats)
    with pytest.raises(ValueError, match=rf"joint_angles\['knee'\] must be shaped \({len(rec)}, 1\)"):
        render_chain_report(rec.model, rec.t_s, quats, {"knee": rec.joint_angles_deg["ankle"]})
    with pytest.raises(ValueError, match="'hip', not joints"):
        render_chain_report(rec.model, rec.t_s, quats, {"hip": rec.joint_angles_deg["knee"]})
    with pytest.raises(ValueError, match="lengths_m for 'thigh' must be"):
        render_chain_report(rec.model, rec.t_s, quats, lengths_m={"thigh": -1})
    with pytest.raises(ValueError, match="frame"):
        render_chain_report(rec.model, rec.t_s, quats, frame="XYZ")
    with pytest.raises(ValueError, match="max_frames"):
        render_chain_report(rec.model, rec.t_s, quats, max_frames=0)
    with pytest.raises(ValueError, match="model must be"):
        render_chain_report("leg", rec.t_s, quats)


def test_write_is_atomic(tmp_path):
    rec = session("knee", 1.0)
    quats = {s: tr.quat for s, tr in rec.segments.items()}
    out = write_chain_report(tmp_path / "knee.html", rec.model, rec.t_s, quats, rec.joint_angles_deg)
    assert out.read_text(encoding="utf-8") == render_chain_report(rec.model, rec.t_s, quats, rec.joint_angles_deg)
    with pytest.raises(ValueError):
        write_chain_report(tmp_path / "bad.html", rec.model, rec.t_s, {"thigh": quats["thigh"]})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["knee.html"]
