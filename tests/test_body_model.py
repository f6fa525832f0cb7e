"""The body model (coahrs.body.model) and its TOML file (coahrs.body.model_file): the tree, every
message for a bad model (naming the file and line), and the round trip model → TOML → model."""

import pickle
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples

from coahrs.body import model_file
from coahrs.body.model import BodyModel, Joint, ModelError, Segment
from coahrs.body.model_file import load_model, model_from_toml, model_to_toml, save_model

HAVE_TOML = any(importlib.util.find_spec(m) is not None for m in ("tomllib", "tomli"))
requires_toml = pytest.mark.skipif(not HAVE_TOML, reason="reading TOML needs Python 3.11 (tomllib) or tomli")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "models"

ARM = """\
name = "right arm"

[[segment]]
name = "thorax"
sensor = "sternum"

[[segment]]
name = "upper_arm"
sensor = "upper_arm_imu"

[[segment]]
name = "forearm"
sensor = "forearm_imu"
mounting = [0.5, 0.5, 0.5, 0.5]

[[joint]]
name = "shoulder"
parent = "thorax"
child = "upper_arm"
type = "ball"
convention = "shoulder"

[[joint]]
name = "elbow"
parent = "upper_arm"
child = "forearm"
type = "2dof"
convention = "axes"
axes = [[0.0, 0.0, 1.0], [0.1, 1.0, 0.0]]
side = "left"
"""


def seg(name, sensor=None, mounting=None):
    return Segment(name, sensor or f"{name}_imu", mounting)


def hinge(name, parent, child, **kw):
    kw.setdefault("convention", "Z")
    return Joint(name, parent, child, kw.pop("type", "hinge"), **kw)


def test_a_tree_of_segments_from_python():
    m = BodyModel((seg("pelvis"), seg("thigh"), seg("shank"), seg("other_thigh")),
                  (hinge("knee", "thigh", "shank"), Joint("hip", "pelvis", "thigh", "ball", "hip"),
                   Joint("hip_l", "pelvis", "other_thigh", "ball", "hip", side="left")))
    assert m.root == "pelvis"
    order = m.order()
    assert order[0] == "pelvis" and order.index("thigh") < order.index("shank") and len(order) == 4
    assert m.parent_joint("shank").name == "knee" and m.parent_joint("pelvis") is None
    assert [j.name for j in m.children("pelvis")] == ["hip", "hip_l"]
    assert m.sensors == ("pelvis_imu", "thigh_imu", "shank_imu", "other_thigh_imu")
    assert m.joint("hip_l").angle_convention().side == "left"
    assert m.joint("knee").dof == 1 and m.joint("hip").dof == 3


def test_axes_and_mountings_are_normalised():
    m = BodyModel((seg("a", mounting=(2.0, 0, 0, 0)), seg("b")),
                  (Joint("j", "a", "b", "hinge", "axis", axes=((0.0, 0.0, 5.0),)),))
    assert m.segment("a").mounting == (1.0, 0.0, 0.0, 0.0)
    assert m.joint("j").axes == ((0.0, 0.0, 1.0),)
    assert m.joint("j").angle_convention().axes == ((0.0, 0.0, 1.0),)


BAD_PYTHON = [
    (lambda: BodyModel(()), "no segments"),
    (lambda: BodyModel((seg("a"), seg("a", "x"))), "two segments are called 'a'"),
    (lambda: BodyModel((seg("a", "s"), seg("b", "s")), (hinge("j", "a", "b"),)), "both carry sensor 's'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "c"),)), "child 'c' is not a segment of the model \\(segments: a, b\\)"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b_imu"),)), "'b_imu' is the sensor of segment 'b'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "a"),)), "connects segment 'a' to itself"),
    (lambda: BodyModel((seg("a"), seg("b"), seg("c")), (hinge("j", "a", "c"), hinge("k", "b", "c"))),
     "'c' is the child of two joints, 'j' and 'k'"),
    (lambda: BodyModel((seg("r"), seg("a"), seg("b"), seg("c")),
                       (hinge("j1", "a", "b"), hinge("j2", "b", "c"), hinge("j3", "c", "a"))),
     "loop: a → b → c → a|loop: b → c → a → b|loop: c → a → b → c"),
    (lambda: BodyModel((seg("a"), seg("b"), seg("c"), seg("d")), (hinge("j", "a", "b"), hinge("k", "c", "d"))),
     "2 roots .*'a', 'c'.*connect them"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention=None),)), "joint 'j' has no convention"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", type="hing"),)), "unknown type 'hing'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention="ZXY"),)),
     "'j' is a hinge \\(1 angle\\) but convention 'ZXY' gives 3: a hinge takes 'axis'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention="knee"),)), "is a hinge .* gives 3"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", type="ball", convention="ZY"),)),
     "is a ball \\(3 angles\\) but convention 'ZY' gives 2"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention="kne"),)), "unknown convention 'kne'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention="axis"),)), "needs the joint's axes: give axis"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", type="2dof", convention="axes", axes=((0, 0, 1),)),)),
     "a 2dof joint has two axes"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", convention="Z", axes=((1, 0, 0),)),)),
     "not those of convention 'Z'"),
    (lambda: BodyModel((seg("a"), seg("b")), (Joint("j", "a", "b", "ball", "hip", axes=((1, 0, 0),)),)), "ball joint has no joint axes"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b", side="up"),)), "side must be 'right' or 'left'"),
    (lambda: seg("a", mounting=(0, 0, 0, 0)), "mounting must be a finite non-zero quaternion"),
    (lambda: Segment("a", "imu", length_m=0.0), "segment 'a': length_m must be a finite length > 0 \\(m\\), got 0.0"),
    (lambda: Segment("a", "imu", length_m=float("nan")), "length_m must be a finite length > 0"),
    (lambda: Segment("a", "imu", length_m="long"), "length_m must be a finite length > 0 \\(m\\), got 'long'"),
    (lambda: BodyModel((seg("a"), seg("b")), (hinge("j", "a", "b"), hinge("j", "b", "a"))), "two joints are called 'j'"),
]


@pytest.mark.parametrize("make, match", BAD_PYTHON)
def test_bad_models_in_python_are_named(make, match):
    with pytest.raises(ModelError, match=match):
        make()


def test_model_errors_are_value_errors_and_pickle():
    with pytest.raises(ValueError):
        BodyModel(())
    e = ModelError("the joints form a loop", path="m.toml", line=4, where=("joint", 1, "child"))
    back = pickle.loads(pickle.dumps(e))
    assert str(back) == "m.toml:4: the joints form a loop" and back.where == ("joint", 1, "child")


def edit(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


BAD_FILES = [
    # (edit of ARM, message, line)
    (lambda t: edit(t, 'child = "forearm"', 'child = "forarm"'), "joint 'elbow': child 'forarm' is not a segment", 26),
    (lambda t: edit(t, 'child = "forearm"', 'child = "forearm_imu"'), "'forearm_imu' is the sensor of segment 'forearm'", 26),
    (lambda t: edit(t, 'child = "forearm"', 'child = "thorax"'), "loop: thorax → upper_arm → thorax", 26),
    (lambda t: edit(t, 'parent = "thorax"', 'parent = "pelvis"'), "parent 'pelvis' is not a segment", 18),
    (lambda t: edit(t, 'convention = "axes"\n', ''), "joint 'elbow' has no convention", 24),
    (lambda t: edit(t, 'type = "2dof"', 'type = "saddle"'), "unknown type 'saddle'", 27),
    (lambda t: edit(t, 'convention = "shoulder"', 'convention = "Y"'), "'shoulder' is a ball .* gives 1", 21),
    (lambda t: edit(edit(edit(t, 'type = "2dof"', 'type = "hinge"'), 'convention = "axes"', 'convention = "ZXY"'),
                    'axes = [[0.0, 0.0, 1.0], [0.1, 1.0, 0.0]]\n', ''),
     "'elbow' is a hinge \\(1 angle\\) but convention 'ZXY' gives 3", 28),
    (lambda t: edit(t, 'sensor = "forearm_imu"', 'sensor = "sternum"'), "segments 'thorax' and 'forearm' both carry sensor 'sternum'", 13),
    (lambda t: edit(t, 'side = "left"', 'sied = "left"'), "unknown key 'sied' in \\[\\[joint\\]\\] 2; the keys are", 30),
    (lambda t: edit(t, '[[joint]]\nname = "shoulder"', '[[joints]]\nname = "shoulder"'), "unknown key 'joints' at the top", 16),
    (lambda t: edit(t, 'mounting = [0.5, 0.5, 0.5, 0.5]', 'mounting = [0.5, 0.5]'), "segment 'forearm': mounting must be", 14),
    (lambda t: edit(t, 'mounting = [0.5, 0.5, 0.5, 0.5]', 'mounting = [0.5, 0.5, 0.5, 0.5]\nlength_m = -0.3'),
     "segment 'forearm': length_m must be a finite length > 0", 15),
    (lambda t: edit(t, 'sensor = "upper_arm_imu"\n', ''), "segment 'upper_arm' has no sensor: give sensor = ", 8),
    (lambda t: edit(t, 'type = "ball"\n', ''), "joint 'shoulder' has no type", 17),
    (lambda t: edit(t, 'axes = [[0.0, 0.0, 1.0], [0.1, 1.0, 0.0]]', 'axes = [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]'),
     "two axes that are not parallel", 28),
    (lambda t: edit(t, 'axes = [[0.0, 0.0, 1.0], [0.1, 1.0, 0.0]]', 'axis = [0.0, 0.0, 1.0]\naxes = [[0.0, 0.0, 1.0]]'),
     "both axis and axes", 30),
    (lambda t: t + '\n[[segment]]\nname = "hand"\nsensor = "hand_imu"\n', "2 roots .*'thorax', 'hand'", 33),
    # Parser errors: the line the TOML parser gives.
    (lambda t: edit(t, 'type = "2dof"', 'type = 2dof'), "not valid TOML: ", 27),
    (lambda t: edit(t, 'name = "right arm"', 'name = "right arm'), "not valid TOML: ", 1),
]


@requires_toml
@pytest.mark.parametrize("change, match, line", BAD_FILES)
def test_bad_model_files_name_the_file_and_line(tmp_path, change, match, line):
    path = tmp_path / "arm.toml"
    path.write_text(change(ARM), encoding="utf-8")
    with pytest.raises(ModelError, match=match) as info:
        load_model(path)
    assert str(info.value).startswith(f"{path}:{line}: "), str(info.value)
    assert info.value.path == str(path) and info.value.line == line


@requires_toml
def test_a_model_file_that_is_not_text_is_named(tmp_path):
    path = tmp_path / "model.toml"
    path.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ModelError, match=f"^{path}: not a UTF-8 text file"):
        load_model(path)


def test_without_a_toml_parser_the_message_says_what_to_do(monkeypatch):
    monkeypatch.setattr(model_file, "_toml_parser", lambda: None)
    with pytest.raises(ModelError, match="^m.toml: reading a model file needs Python 3.11 .* or the tomli package"):
        model_from_toml(ARM, source="m.toml")


@requires_toml
def test_arm_file_reads_as_written():
    m = model_from_toml(ARM)
    assert m.name == "right arm" and m.root == "thorax" and m.order() == ("thorax", "upper_arm", "forearm")
    elbow = m.joint("elbow")
    assert elbow.type == "2dof" and elbow.side == "left"
    assert np.allclose(elbow.axes[1], np.array([0.1, 1.0, 0.0]) / np.hypot(0.1, 1.0))
    assert m.segment("forearm").mounting == (0.5, 0.5, 0.5, 0.5) and m.segment("thorax").mounting is None
    assert m.joint("shoulder").angle_convention().angle_names == ("plane_of_elevation", "elevation", "axial_rotation")


@requires_toml
@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_models_load_and_round_trip(path):
    m = load_model(path)
    assert len(m.segments) >= 2 and all(j.angle_convention().dof == j.dof for j in m.joints)
    assert model_from_toml(model_to_toml(m)) == m


@requires_toml
def test_examples_include_a_knee_and_an_arm():
    names = {p.stem for p in EXAMPLES.glob("*.toml")}
    assert {"knee", "arm"} <= names
    assert load_model(EXAMPLES / "knee.toml").joint("knee").type == "hinge"
    assert load_model(EXAMPLES / "arm.toml").joint("elbow").type == "2dof"


@requires_toml
def test_round_trip_model_to_toml_to_model(tmp_path):
    m = BodyModel(
        (seg("pelvis", mounting=(0.3, -0.1, 0.9, 0.2)), seg("thigh \"L\""), Segment("shank", "imu é", length_m=0.42),
         seg("foot")),
        (Joint("hip", "pelvis", "thigh \"L\"", "ball", "hip", side="left"),
         Joint("knee", "thigh \"L\"", "shank", "hinge", "axis", axes=((0.1, 0.2, 1.0),), side="left"),
         Joint("ankle", "shank", "foot", "2dof", "axes", axes=((0.0, 0.0, 1.0), (1.0, 0.3, 0.0)))),
        name="left leg, \"test\"\tmodel")
    text = model_to_toml(m)
    assert model_from_toml(text) == m
    assert model_from_toml(text).segment("shank").length_m == 0.42 and m.segment("foot").length_m is None
    path = tmp_path / "leg.toml"
    save_model(m, path)
    assert load_model(path) == m
    assert path.read_text(encoding="utf-8") == text
    assert [p.name for p in tmp_path.iterdir()] == ["leg.toml"]  # no temporary file left behind


@requires_toml
def test_check_sensors_names_the_missing_ones():
    m = model_from_toml(ARM)
    m.check_sensors(["sternum", "upper_arm_imu", "forearm_imu", "spare"])
    with pytest.raises(ModelError, match="sensors 'upper_arm_imu', 'forearm_imu', which the recordings do not have"):
        m.check_sensors(["sternum"])


@requires_toml
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4), st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
       st.text(min_size=1, max_size=12).filter(str.strip), st.sampled_from(["right", "left"]))
@examples(200)
def test_any_model_round_trips_through_toml(mounting, axis, name, side):
    if np.linalg.norm(mounting) < 1e-3 or np.linalg.norm(axis) < 1e-3:
        return
    m = BodyModel((seg("a", mounting=tuple(mounting)), seg(name, sensor=name + "!")),
                  (Joint("j", "a", name, "hinge", "axis", axes=(tuple(axis),), side=side),), name=name)
    assert model_from_toml(model_to_toml(m)) == m


def test_a_model_error_is_an_input_error_for_the_command_line():
    from coahrs.errors import EXIT_INPUT, classify

    assert classify(ModelError("the joints form a loop", path="m.toml", line=3)) == (
        EXIT_INPUT, "m.toml:3: the joints form a loop")
