"""Joint angles of a session (coahrs.body.estimate_joints, JointsObserver, coahrs joints): on the chain
simulator's exact truth, with the model's mountings, functional calibration and static poses; streamed
equal to batch bit for bit; the command line end to end on files written from the simulator."""

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coahrs import sim
from coahrs.body import (BodyModel, CalibrationError, Joint, JointsObserver, Segment, convention, estimate_joints,
                         load_model, read_model_session, save_model, session_from_recordings,
                         simulate_chain)
from coahrs.body.joints_files import read_joints_csv
from coahrs.cli import main
from coahrs.io import Recording
from coahrs.joints_pipeline import run_joints
from coahrs.quaternion import quat_angle, quat_conj, quat_mul, quat_rotate

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
SETTLE_S = 5.0           # the observers converge from their first sample


def session_of(chain, *, still_s=0.0):
    """The chain's sensors as a Session; with ``still_s``, that long a stretch held still in the
    chain's first pose is put before the movement (its truth: the first sample's)."""
    k = int(round(still_s * chain.rate_hz))
    recs = {}
    up = np.array([0.0, 0.0, 9.81]) if chain.frame == "ENU" else np.array([0.0, 0.0, -9.81])
    for name, m in chain.sensors.items():
        q0 = m.quat[0]
        field = quat_rotate(q0, m.mag[0])
        gyr = np.vstack([np.zeros((k, 3)), m.gyr])
        acc = np.vstack([np.tile(quat_rotate(quat_conj(q0), up), (k, 1)), m.acc])
        mag = np.vstack([np.tile(quat_rotate(quat_conj(q0), field), (k, 1)), m.mag])
        t = np.concatenate([np.arange(k) / chain.rate_hz, chain.t_s + k / chain.rate_hz])
        recs[name] = Recording(gyr=gyr, acc=acc, mag=mag, rate_hz=chain.rate_hz, name=name, t_s=t)
    return session_from_recordings(recs)


def with_mountings(model, chain):
    """``model`` with every segment's mounting the simulator's."""
    return BodyModel(tuple(replace(s, mounting=tuple(chain.mounting[s.sensor])) for s in model.segments),
                     model.joints, model.name)


def rel_error_deg(result, chain, joint):
    """Per sample: the rotation angle (deg) between the estimated and the true relative orientation
    of the joint's segments."""
    j = result.model.joint(joint)
    est = quat_mul(quat_conj(result.segment_quat[j.parent]), result.segment_quat[j.child])
    return np.rad2deg(quat_angle(quat_mul(quat_conj(chain.joint_quat[joint]), est)))


def sensor_error_deg(result, chain, sensor):
    return np.rad2deg(quat_angle(quat_mul(quat_conj(chain.sensors[sensor].quat), result.sensor_quat[sensor])))


@pytest.fixture(scope="module")
def knee_chain():
    return simulate_chain(load_model(MODELS / "knee.toml"), 60.0, 100.0, movement="varied", seed=11)


@pytest.fixture(scope="module")
def arm_chain():
    return simulate_chain(load_model(MODELS / "arm.toml"), 60.0, 100.0, movement="varied", seed=12,
                          mounting={"upper_arm_imu": [0.9, 0.1, -0.3, 0.2]})


@pytest.fixture(scope="module")
def leg_chain():
    return simulate_chain(load_model(MODELS / "leg.toml"), 60.0, 100.0, movement="gait", seed=13)


# --- the model's mountings: the joints as good as the sensors' orientations ------------------------


@pytest.mark.parametrize("which", ["knee", "arm", "leg"])
def test_known_mountings_give_the_truth_within_the_sensors_errors(which, knee_chain, arm_chain, leg_chain):
    chain = {"knee": knee_chain, "arm": arm_chain, "leg": leg_chain}[which]
    model = with_mountings(chain.model, chain)
    result = estimate_joints(model, session_of(chain), frame=chain.frame)
    after = chain.t_s >= SETTLE_S
    assert all(a.method == "given" for a in result.alignments.values())
    for s in model.segments:
        # a segment is its sensor turned by the exact mounting: the same error, to round-off
        seg_err = np.rad2deg(quat_angle(quat_mul(quat_conj(chain.segments[s.name].quat), result.segment_quat[s.name])))
        np.testing.assert_allclose(seg_err, sensor_error_deg(result, chain, s.sensor), atol=1e-6)
    for j in model.joints:
        rel = rel_error_deg(result, chain, j.name)
        bound = sum(sensor_error_deg(result, chain, model.segment(x).sensor) for x in (j.parent, j.child))
        assert np.all(rel[after] <= bound[after] + 1e-6)        # the triangle inequality of rotations
        err = np.abs(result.angles_deg[j.name] - chain.joint_angles_deg[j.name])[after]
        if j.type == "hinge":
            # a hinge's angle is the twist of the relative orientation: off by at most its error
            assert np.all(err[:, 0] <= rel[after] + 1e-6)
        else:
            assert np.sqrt(np.mean(err ** 2)) <= 2.0 * np.sqrt(np.mean(rel[after] ** 2)) + 0.1
    rom = result.range_of_motion
    for j in model.joints:
        for k, name in enumerate(result.angle_names[j.name]):
            a = result.angles_deg[j.name][:, k]
            assert rom[j.name][name] == {"min_deg": a.min(), "max_deg": a.max(), "range_deg": a.max() - a.min()}


# --- functional calibration ------------------------------------------------------------------


def _up_to_sign_and_zero(est, truth):
    """``(sign, spread)``: the sign that matches ``est`` to ``truth`` and the standard deviation
    (deg) of what is left, the offset taken out (functional calibration leaves the zero free)."""
    spreads = {s: float(np.std(est - s * truth)) for s in (1.0, -1.0)}
    sign = min(spreads, key=spreads.get)
    return sign, spreads[sign]


def test_functional_hinge_gives_the_truth_up_to_the_calibrations_figures(knee_chain):
    chain = knee_chain
    result = estimate_joints(chain.model, session_of(chain), frame=chain.frame)      # auto: functional
    after = chain.t_s >= SETTLE_S
    thigh, shank = result.alignments["thigh"], result.alignments["shank"]
    assert thigh.method == shank.method == "hinge_seel2012"
    q = thigh.quality
    tilt = q["bias_axis_error_deg"] + 3.0 * max(thigh.quality["axis_std_deg"], shank.quality["axis_std_deg"])
    for a in (thigh, shank):
        # the true axis (Z of both segments) in the sensor's axes lands on ±Z within the figures
        true_axis = quat_rotate(quat_conj(chain.mounting[a.sensor]), np.array([0.0, 0.0, 1.0]))
        got = a.to_segment(true_axis)
        assert np.rad2deg(np.arccos(min(abs(got[2]), 1.0))) <= tilt
    _, spread = _up_to_sign_and_zero(result.angles_deg["knee"][after, 0], chain.joint_angles_deg["knee"][after, 0])
    rel = np.sqrt(np.mean(sensor_error_deg(result, chain, "thigh_imu")[after] ** 2)
                  + np.mean(sensor_error_deg(result, chain, "shank_imu")[after] ** 2))
    assert spread <= rel + tilt


def test_functional_hinge_zero_is_the_still_pose_else_the_mean_angle(knee_chain):
    chain = knee_chain
    truth = chain.joint_angles_deg["knee"][:, 0]
    # no still stretch: the zero at the angle's circular mean, so a range under 180° never wraps
    # (the mean of the calibration's offline orientations: within a degree of the estimate's)
    moving = estimate_joints(chain.model, session_of(chain), frame=chain.frame)
    angle = np.deg2rad(moving.angles_deg["knee"][:, 0])
    assert abs(np.rad2deg(np.arctan2(np.mean(np.sin(angle)), np.mean(np.cos(angle))))) < 1.0
    assert np.ptp(moving.angles_deg["knee"][:, 0]) < np.ptp(truth) + 15.0 < 180.0
    assert moving.alignments["shank"].quality["zero_still_s"] == 0.0
    # 3 s held still in the first pose before the movement: that pose is the zero, and the angle
    # is the truth's change from it, up to the axis' sign
    still = estimate_joints(chain.model, session_of(chain, still_s=3.0), frame=chain.frame)
    q = still.alignments["shank"].quality
    assert 2.5 <= q["zero_still_s"] <= 3.0
    k = 300
    got = still.angles_deg["knee"][:, 0]
    assert abs(np.mean(got[50:k - 50])) < 0.5
    sign, _ = _up_to_sign_and_zero(got[k:], truth)
    after = slice(k + int(SETTLE_S * chain.rate_hz), None)
    err = got[after] - sign * (truth[int(SETTLE_S * chain.rate_hz):] - truth[0])
    assert np.sqrt(np.mean(err ** 2)) < 6.0, np.sqrt(np.mean(err ** 2))


def elbow_session(seed, duration_s=30.0):
    """An elbow (2 DoF, ``ZY``) moved about both axes independently and widely, the upper arm turning
    freely (the chain simulator's reaching moves the two angles in lockstep, which no functional
    calibration can resolve); each sensor at a random mounting, MEMS noise and bias. Returns the
    model, the session, the true angles (deg) and the mountings."""
    rng = np.random.default_rng(seed)
    parent = sim.random_rotation(duration_s, 100.0, frame="ENU", seed=seed, max_rate_dps=60.0)
    t = parent.t_s
    f1, f2 = rng.uniform(0.2, 0.5, 2), rng.uniform(0.2, 0.6, 2)
    alpha = 60 + 40 * np.sin(2 * np.pi * f1[0] * t + 1) + 15 * np.sin(2 * np.pi * f1[1] * t)
    beta = 30 * np.sin(2 * np.pi * f2[0] * t + 2) + 15 * np.sin(2 * np.pi * f2[1] * t + 0.5)
    mounts = [q / np.linalg.norm(q) for q in rng.standard_normal((2, 4))]
    model = BodyModel((Segment("upper_arm", "u"), Segment("forearm", "f")),
                      (Joint("elbow", "upper_arm", "forearm", "2dof", "ZY"),))
    child = quat_mul(parent.quat, convention("ZY").rotation(np.column_stack([alpha, beta])))
    zero = np.zeros((t.shape[0], 3))
    recs = {}
    for k, (name, q, m) in enumerate((("u", parent.quat, mounts[0]), ("f", child, mounts[1]))):
        r = sim.simulate(sim.trajectory_from_attitude(t, quat_mul(q, m), zero, zero, 100.0, "ENU"), seed=seed + 1000 * k)
        recs[name] = Recording(gyr=r.gyr, acc=r.acc, mag=r.mag, rate_hz=100.0, name=name, t_s=t)
    return model, session_from_recordings(recs), np.column_stack([alpha, beta]), mounts


def test_functional_two_dof_elbow_gives_the_truth_up_to_its_figures():
    model, session, truth, _ = elbow_session(1)
    result = estimate_joints(model, session, frame="ENU")          # auto: functional for both
    after = session.t_s >= SETTLE_S
    fore = result.alignments["forearm"]
    assert result.alignments["upper_arm"].method == fore.method == "2dof_laidig2022"
    q = fore.quality
    for k in range(2):
        _, spread = _up_to_sign_and_zero(result.angles_deg["elbow"][after, k], truth[after, k])
        assert spread < 1.0 + q["residual_axis_tilt_deg"] + 3.0 * q["axis_std_deg"]
    # the model's mounting where it gives one: the upper arm keeps it, the forearm is calibrated
    given = BodyModel((replace(model.segments[0], mounting=(1.0, 0.0, 0.0, 0.0)), model.segments[1]), model.joints)
    with pytest.warns(UserWarning, match="declared 2dof .* axes in the sensors"):   # that mounting is not the truth
        auto = estimate_joints(given, session, frame="ENU")
    assert auto.alignments["upper_arm"].method == "given" and auto.alignments["forearm"].method == "2dof_laidig2022"


# --- static pose -----------------------------------------------------------------------------


@pytest.mark.parametrize("window", [(0.2, 1.8), None])
def test_static_pose_gives_the_truth_within_the_sensors_errors(leg_chain, window):
    chain = leg_chain
    session = session_of(chain, still_s=2.0)
    pose = {s: chain.segments[s].quat[0] for s in chain.segments}
    result = estimate_joints(chain.model, session, frame=chain.frame, calibration="static", pose=pose,
                             static_window_s=window)
    assert all(a.method == "static_pose" and a.quality["spread_deg"] < 1.0 for a in result.alignments.values())
    if window is None:                                   # found: the still stretch at the start
        assert all(a.quality["still_start_s"] < 0.1 and a.quality["still_s"] >= 1.5
                   for a in result.alignments.values())
    k = int(round(2.0 * chain.rate_hz))
    after = session.t_s[k:] >= SETTLE_S
    for j in chain.model.joints:
        err = (result.angles_deg[j.name][k:] - chain.joint_angles_deg[j.name])[after]
        est = quat_mul(quat_conj(result.segment_quat[j.parent][k:]), result.segment_quat[j.child][k:])
        rel = np.rad2deg(quat_angle(quat_mul(quat_conj(chain.joint_quat[j.name]), est)))[after]
        assert np.sqrt(np.mean(err ** 2)) <= 2.0 * np.sqrt(np.mean(rel ** 2)) + 0.5


def test_static_with_the_vertical_only_leaves_the_heading_free(leg_chain):
    chain = leg_chain
    result = estimate_joints(chain.model, session_of(chain, still_s=2.0), frame=chain.frame, calibration="static")
    for a in result.alignments.values():
        # an N-pose without the direction faced: each sensor's vertical onto its segment's Y, the
        # rotation about Y left free
        assert a.method == "vertical" and np.allclose(a.free_axis, [0.0, 1.0, 0.0])
        up = quat_rotate(quat_conj(chain.sensors[a.sensor].quat[0]), np.array([0.0, 0.0, 1.0]))
        np.testing.assert_allclose(a.to_segment(up), [0.0, 1.0, 0.0], atol=1e-9)


# --- impossible choices ----------------------------------------------------------------------


def test_impossible_calibrations_say_why(leg_chain, knee_chain):
    session = session_of(leg_chain)
    with pytest.raises(CalibrationError, match="'foot': functional calibration needs a hinge or 2-DoF joint.*ball"):
        estimate_joints(leg_chain.model, session, calibration={"foot": "functional"})
    with pytest.raises(CalibrationError, match="'thigh': the model gives no mounting"):
        estimate_joints(leg_chain.model, session, calibration="model")
    with pytest.raises(CalibrationError, match=r"'thigh': calibration 'given' needs its rotation: mountings="):
        estimate_joints(leg_chain.model, session, calibration="given")
    with pytest.raises(CalibrationError, match="static calibration of .*no still stretch.*static_window_s="):
        estimate_joints(leg_chain.model, session, calibration="static")
    with pytest.raises(ValueError, match="calibration for segment 'thigh' must be one of"):
        estimate_joints(leg_chain.model, session, calibration={"thigh": "magic"})
    with pytest.raises(ValueError, match="calibration names 'hip'"):
        estimate_joints(leg_chain.model, session, calibration={"hip": "static"})
    # a knee that hardly moves: the functional calibration's own message, naming the joint
    still = session_of(knee_chain, still_s=20.0)
    short = session_from_recordings({n: replace(r, gyr=r.gyr[:1500], acc=r.acc[:1500], mag=r.mag[:1500],
                                                t_s=r.t_s[:1500]) for n, r in still.recordings.items()})
    with pytest.raises(CalibrationError, match="joint 'knee', functional calibration: .*did not excite"):
        estimate_joints(knee_chain.model, short)
    with pytest.warns(UserWarning, match="joint 'knee' is declared hinge"):   # mountings not the truth
        given = estimate_joints(leg_chain.model, session, calibration="given",
                                mountings={"thigh": [1, 0, 0, 0], "shank_imu": np.eye(3), "foot": [0, 0, 0, 1]})
    assert [a.method for a in given.alignments.values()] == ["given"] * 3


# --- streaming -------------------------------------------------------------------------------


def test_streaming_equals_batch_bit_for_bit_and_resumes(knee_chain):
    chain = knee_chain
    model = with_mountings(chain.model, chain)
    session = session_of(chain)
    result = estimate_joints(model, session, frame="ENU")
    n = 1500
    dt = np.diff(session.t_s, prepend=session.t_s[0] - (session.t_s[1] - session.t_s[0]))

    def samples(i):
        return {s: tuple(v[i] for v in session.inputs(s)) for s in model.sensors}

    obs = JointsObserver(model, result.alignments, frame="ENU")
    got = np.empty((n, 1))
    saved = None
    for i in range(n):
        got[i] = obs.update(samples(i), dt_s=dt[i])["knee"]
        if i == 700:
            saved = obs.state
            seg_700 = obs.segment_quat
    np.testing.assert_array_equal(got, result.angles_deg["knee"][:n])
    np.testing.assert_array_equal(seg_700["shank"], result.segment_quat["shank"][700])
    again = JointsObserver(model, result.alignments, frame="ENU")
    again.state = saved
    for i in range(701, n):
        last = again.update(samples(i), dt_s=dt[i])
    np.testing.assert_array_equal(last["knee"], result.angles_deg["knee"][n - 1])
    blocks = JointsObserver(model, result.alignments, frame="ENU")
    first = blocks.process({s: tuple(v[:600] for v in session.inputs(s)) for s in model.sensors}, dt_s=dt[:600])
    rest = blocks.process({s: tuple(v[600:n] for v in session.inputs(s)) for s in model.sensors}, dt_s=dt[600:n])
    np.testing.assert_array_equal(np.vstack([first["knee"], rest["knee"]]), result.angles_deg["knee"][:n])
    with pytest.raises(ValueError, match="alignments lacks segment 'shank'"):
        JointsObserver(model, {"thigh": result.alignments["thigh"]})


# --- files and the command line ----------------------------------------------------------------


def write_sensor_csv(path, session, sensor):
    gyr, acc, mag = session.inputs(sensor)
    names = (["time_s"] + [f"gyr_{a}_rad_s" for a in "xyz"] + [f"acc_{a}_m_s2" for a in "xyz"]
             + [f"mag_{a}" for a in "xyz"])
    data = np.column_stack([session.t_s, gyr, acc, mag])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def test_cli_writes_the_joint_angles_of_per_sensor_files(tmp_path, knee_chain, capsys):
    chain = knee_chain
    model = with_mountings(chain.model, chain)
    save_model(model, tmp_path / "knee.toml")
    session = session_of(chain)
    for s in model.sensors:
        write_sensor_csv(tmp_path / f"{s}.csv", session, s)
    out = tmp_path / "knee_angles.csv"
    rc = main(["joints", str(tmp_path / "knee.toml"), str(tmp_path / "thigh_imu.csv"), str(tmp_path / "shank_imu.csv"),
               "-o", str(out), "--frame", "ENU", "--segments", "--plot", str(tmp_path / "knee.png"),
               "--report", str(tmp_path / "knee.html")])
    text = capsys.readouterr().out
    assert rc == 0 and f"wrote {tmp_path / 'knee.html'}" in text
    assert "range of motion (deg):" in text and "knee angle:" in text and "thigh (thigh_imu): given" in text
    table = read_joints_csv(out)
    assert list(table)[:2] == ["time_s", "knee_angle_deg"] and "shank_qw" in table
    after = table["time_s"] >= SETTLE_S
    err = (table["knee_angle_deg"] - chain.joint_angles_deg["knee"][:, 0])[after]
    assert np.sqrt(np.mean(err ** 2)) < 5.0
    python = estimate_joints(model, read_model_session(model, tmp_path), frame="ENU")   # a folder: the same
    np.testing.assert_allclose(table["knee_angle_deg"], python.angles_deg["knee"][:, 0], atol=1e-7)
    assert (tmp_path / "knee.png").stat().st_size > 0
    # the report is the chain report of these segment orientations and angles (its data are the page's)
    from coahrs.report_chain import render_chain_report

    page = render_chain_report(model, python.t_s, python.segment_quat,
                               {j: (python.angle_names[j], a) for j, a in python.angles_deg.items()},
                               frame="ENU", title=f"Joint angles: {model.name or 'body model'}")
    assert (tmp_path / "knee.html").read_text(encoding="utf-8") == page
    assert "heading through the joints:" in text and "knee (hinge): the child's heading held" in text
    # --constraint none: every sensor alone, as estimate_joints(constraint=None)
    alone = tmp_path / "alone.csv"
    assert main(["joints", str(tmp_path / "knee.toml"), str(tmp_path), "-o", str(alone), "--frame", "ENU",
                 "--constraint", "none"]) == 0
    assert "heading through the joints:" not in capsys.readouterr().out
    none = estimate_joints(model, read_model_session(model, tmp_path), frame="ENU", constraint=None)
    np.testing.assert_allclose(read_joints_csv(alone)["knee_angle_deg"], none.angles_deg["knee"][:, 0], atol=1e-7)
    assert not np.allclose(none.angles_deg["knee"], python.angles_deg["knee"])


def test_cli_errors_are_one_line_and_leave_no_file(tmp_path, leg_chain, capsys):
    chain = leg_chain
    session = session_of(chain)
    for s in ("thigh_imu", "shank_imu"):
        write_sensor_csv(tmp_path / f"{s}.csv", session, s)
    write_sensor_csv(tmp_path / "other.csv", session, "foot_imu")
    out = tmp_path / "leg.csv"
    model = str(MODELS / "leg.toml")
    cases = [
        ([str(tmp_path / "thigh_imu.csv"), str(tmp_path / "shank_imu.csv")], "no file of sensor 'foot_imu'.*--sensor foot_imu=FILE"),
        ([str(tmp_path / "thigh_imu.csv"), str(tmp_path / "other.csv")], "other.csv: its name matches no sensor"),
        ([str(tmp_path / "thigh_imu.csv"), str(tmp_path / "shank_imu.csv"), "--sensor", f"foot_imu={tmp_path / 'none.csv'}"],
         "none.csv: no such file"),
        ([str(tmp_path / "thigh_imu.csv"), str(tmp_path / "shank_imu.csv"), "--sensor", f"foot_imu={tmp_path / 'other.csv'}",
          "--calibration", "foot=functional"], "'foot': functional calibration needs a hinge.*--calibration static"),
        ([str(tmp_path)], "no file of sensor 'foot_imu' in the folder"),
    ]
    for argv, pattern in cases:
        rc = main(["joints", model, *argv, "-o", str(out)])
        err = capsys.readouterr().err
        assert rc == 1, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("coahrs: error: ")
        assert re.search(pattern, lines[0]), lines[0]
        assert not out.exists() and not list(tmp_path.glob(".leg.csv.*"))
    loop = tmp_path / "loop.toml"
    loop.write_text((MODELS / "knee.toml").read_text() + '\n[[joint]]\nname = "back"\nparent = "shank"\nchild = "thigh"\n'
                    'type = "hinge"\nconvention = "Z"\n')
    rc = main(["joints", str(loop), str(tmp_path), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "loop" in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_run_joints_is_the_command_in_one_call(tmp_path, knee_chain):
    chain = knee_chain
    session = session_of(chain)
    for s in chain.model.sensors:
        write_sensor_csv(tmp_path / f"{s}.csv", session, s)
    result = run_joints(MODELS / "knee.toml", tmp_path, tmp_path / "out.csv", frame="ENU")
    assert result.alignments["shank"].method == "hinge_seel2012"
    np.testing.assert_allclose(read_joints_csv(tmp_path / "out.csv")["knee_angle_deg"], result.angles_deg["knee"][:, 0],
                               atol=1e-7)


def test_plot_joint_angles_draws_every_angle(knee_chain):
    from coahrs.plotting import plot_joint_angles

    fig = plot_joint_angles(knee_chain.t_s, {"knee": {"angle": knee_chain.joint_angles_deg["knee"][:, 0]},
                                             "other": np.zeros((len(knee_chain), 2))}, title="t")
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert gids == {"knee-angle", "other-angle 1", "other-angle 2"}
    with pytest.raises(ValueError, match=r"angles_by_joint\['b'\]\['x'\] must be shaped \(3,\)"):
        plot_joint_angles(None, {"a": {"x": np.zeros(3)}, "b": {"x": np.zeros(4)}})


def test_batch_of_session_folders_goes_on_past_a_broken_one_and_resumes(tmp_path, knee_chain, capsys):
    pytest.importorskip("distributed", reason="dask.distributed is not installed")
    from coahrs.batch import run_batch

    chain = knee_chain
    model = with_mountings(chain.model, chain)
    save_model(model, tmp_path / "knee.toml")
    session = session_of(chain)
    for name, sensors in (("s1", model.sensors), ("s2", ["thigh_imu"])):
        (tmp_path / name).mkdir()
        for s in sensors:
            write_sensor_csv(tmp_path / name / f"{s}.csv", session, s)
    out = tmp_path / "out"
    folders = [tmp_path / "s1", tmp_path / "s2"]
    rc = run_batch(folders, out, model=tmp_path / "knee.toml", workers=1, joints={"calibration": "model"})
    text = capsys.readouterr().out
    assert rc == 1 and "1 done, 0 skipped, 1 failed" in text
    doc = json.loads((out / "summary.json").read_text())
    assert [f["status"] for f in doc["files"]] == ["done", "failed"]
    assert "no file of sensor 'shank_imu' in the folder" in doc["files"][1]["reason"]
    assert not (out / "s2.csv").exists()
    here = run_joints(tmp_path / "knee.toml", tmp_path / "s1", tmp_path / "s1.csv", calibration="model")
    assert (out / "s1.csv").read_bytes() == (tmp_path / "s1.csv").read_bytes()
    assert "knee angle:" in doc["files"][0]["summary"] and len(here) == len(chain)
    rc = run_batch(folders, out, model=tmp_path / "knee.toml", workers=1, joints={"calibration": "model"})
    assert rc == 1 and "0 done, 1 skipped, 1 failed" in capsys.readouterr().out
    # the command line; a changed option is not the output on file: done again
    rc = main(["batch", "--model", str(tmp_path / "knee.toml"), str(folders[0]), "-o", str(out), "--workers", "1",
               "--calibration", "model", "--set", "k_lin_incl=0.5"])
    assert rc == 0 and "1 done, 0 skipped" in capsys.readouterr().out
    rc = main(["batch", "--model", str(tmp_path / "knee.toml"), str(folders[0]), "-o", str(out), "--output-format", "h5"])
    assert rc == 2 and "--output-format h5: joints files are CSV" in capsys.readouterr().err


@pytest.mark.parametrize("pose", ["npose", "tpose"])
def test_named_poses_with_the_direction_faced_give_the_mountings(pose):
    from coahrs.body import calibrate_segments, pose_orientation

    model = load_model(MODELS / "arm.toml")
    model = BodyModel(tuple(replace(s, mounting=None) for s in model.segments), model.joints)
    rng = np.random.default_rng(5)
    forward = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    recs, quats, mounts = {}, {}, {}
    for s in model.segments:
        m = rng.standard_normal(4)
        mounts[s.name] = m / np.linalg.norm(m) * np.sign(m[0])
        held = pose_orientation("abducted" if pose == "tpose" else "upright", forward, frame="ENU")
        q = np.tile(quat_mul(held, mounts[s.name]), (300, 1))          # 3 s held still
        quats[s.sensor] = q
        recs[s.sensor] = Recording(gyr=np.zeros((300, 3)), acc=quat_rotate(quat_conj(q), np.array([0, 0, 9.81])),
                                   mag=None, rate_hz=100.0, name=s.sensor, t_s=np.arange(300) / 100.0)
    session = session_from_recordings(recs)
    got = calibrate_segments(model, session, quats, calibration="static", pose=pose, forward=forward, frame="ENU")
    for name, a in got.items():
        assert a.method == "static_pose" and a.quality["spread_deg"] < 1e-6
        np.testing.assert_allclose(a.mounting * np.sign(a.mounting[0]), mounts[name], atol=1e-9)
    # without the direction faced, the vertical only: the same up axis, the heading free
    vertical = calibrate_segments(model, session, quats, calibration="static", pose=pose, frame="ENU")
    for name, a in vertical.items():
        sensor = model.segment(name).sensor
        true_up = quat_rotate(quat_conj(mounts[name]), a.free_axis)       # the segment's up axis in sensor axes
        np.testing.assert_allclose(quat_rotate(quat_conj(quats[sensor][0]), np.array([0, 0, 1.0])), true_up, atol=1e-9)
        assert a.method == "vertical"
        np.testing.assert_allclose(a.to_segment(true_up), a.free_axis, atol=1e-9)
    # upright: the long axis Y up; an arm held out to the right side: its Z up
    np.testing.assert_allclose(vertical["forearm"].free_axis, [0, 1, 0] if pose == "npose" else [0, 0, 1], atol=1e-12)


def test_one_file_of_prefixed_columns_and_usage_errors(tmp_path, knee_chain, capsys):
    chain = knee_chain
    session = session_of(chain)
    names, cols = ["time_s"], [session.t_s]
    for s in chain.model.sensors:
        gyr, acc, _ = session.inputs(s)
        names += [f"{s}_gyr_{a}_rad_s" for a in "xyz"] + [f"{s}_acc_{a}_m_s2" for a in "xyz"]
        cols += [gyr, acc]
    np.savetxt(tmp_path / "both.csv", np.column_stack(cols), delimiter=",", header=",".join(names), comments="",
               fmt="%.17g")
    model = with_mountings(chain.model, chain)
    both = read_model_session(model, tmp_path / "both.csv")
    assert both.sensors == model.sensors
    np.testing.assert_array_equal(both.inputs("shank_imu")[0], session.inputs("shank_imu")[0])
    assert main(["joints", str(MODELS / "knee.toml"), str(tmp_path / "both.csv"), "--calibration", "magic"]) == 2
    assert "--calibration 'magic': choose from auto, model" in capsys.readouterr().err
    assert main(["joints", str(MODELS / "knee.toml"), str(tmp_path / "both.csv"), "--static-window", "1"]) == 2
    assert "--static-window '1': expected 2 numbers" in capsys.readouterr().err


def test_offline_orientations_are_estimated_only_for_a_calibration_that_needs_them(knee_chain, monkeypatch):
    import coahrs.body.joints as joints

    variants = []
    real = joints.estimate

    def counting(*args, **kwargs):
        variants.append(kwargs.get("variant"))
        return real(*args, **kwargs)

    monkeypatch.setattr(joints, "estimate", counting)
    session = session_of(knee_chain)
    model = with_mountings(knee_chain.model, knee_chain)
    estimate_joints(model, session, frame="ENU", constraint=None)                      # the model's mountings
    assert variants == ["extended", "extended"]
    variants.clear()
    estimate_joints(knee_chain.model, session, frame="ENU", constraint=None)           # functional: the zero
    assert variants == ["offline", "offline", "extended", "extended"]   # the calibration's first, then each alone
    # with the knee's heading constraint the C chain estimates both sensors itself: none alone
    variants.clear()
    estimate_joints(model, session, frame="ENU")
    assert variants == []
    variants.clear()
    estimate_joints(knee_chain.model, session, frame="ENU")
    assert variants == ["offline", "offline"]
