"""OpenAXES robot recordings (../shared/data/openaxes, not shipped with a clone) as sessions of two
sensors: the broken time syncs found, the relative orientation's hinge angle near the encoders'."""

import numpy as np
import pytest

import coahrs
from openaxes_fixture import FOLDER, SKIP_REASON, oa

pytestmark = pytest.mark.skipif(FOLDER is None, reason=SKIP_REASON)


def test_each_scenario_is_a_session_of_two_sensors_and_the_broken_syncs_are_found():
    broken = {}
    for sc in oa.scenarios(FOLDER):
        s = oa.read_session(FOLDER, sc)
        assert s.sensors == (oa.PARENT, oa.CHILD) and s.rate_hz == oa.RATE_HZ
        np.testing.assert_allclose(np.diff(s.t_s), 1.0 / oa.RATE_HZ)
        assert s.recordings[oa.PARENT].mag is None
        checks = oa.check_sync(s, FOLDER, sc)
        if not all(c.ok for c in checks):
            broken[sc] = [c.sensor for c in checks if not c.ok]
    # the README: "in circle-200 and triangle-100 the time synchronisation of IMU and robot data failed"
    assert broken == {"circle-200": ["radius"], "triangle-100": ["radius", "carpus"]}


def test_hinge_angle_of_a_synchronised_scenario():
    sc = "circle-250"
    s = oa.read_session(FOLDER, sc)
    q = s.relative_orientation(oa.PARENT, oa.CHILD, joint=None)
    truth = oa.truth_rel(FOLDER, sc, len(s))
    gp, gc = s.recordings[oa.PARENT].gyr, s.recordings[oa.CHILD].gyr
    hinge, rotation = oa.hinge_angle_errors(q, truth, gp, gc)
    assert hinge < 1.5 and rotation < 1.5          # 0.74° and 0.92° at the time of writing
    # about the axis of the library's functional calibration (gyroscopes only): as good
    seel, same_rotation = oa.hinge_angle_errors(q, truth, gp, gc, axis=oa.functional_axis(gp, gc))
    assert seel < hinge + 0.1 and same_rotation == rotation    # 0.72°
    # against the clock of a broken scenario the same estimate is far off
    bad = oa.read_session(FOLDER, "circle-200")
    q = bad.relative_orientation(oa.PARENT, oa.CHILD, joint=None)
    _, rotation = oa.hinge_angle_errors(q, oa.truth_rel(FOLDER, "circle-200", len(bad)),
                                        bad.recordings[oa.PARENT].gyr, bad.recordings[oa.CHILD].gyr)
    assert rotation > 10.0


def test_calibrated_gyros_in_6d_keep_the_narrow_prior_at_a_start_in_motion():
    # Without a field the bias filter's low-passes run on through the accelerometer filter's warm-up
    # (coahrs_bias_filter_restart, bias.h), so its first measurements confirm the prior. Restarted
    # there as with a field, the robot's first accelerations parted the wide prior's filter from
    # the narrow one's by up to 1.02 deg/s, half the sensors took it over, and the relative
    # rotation angle went from 1.41 to 2.17 deg. Measured: every synchronised sensor at most
    # 0.27 deg/s before its first rest (0.65-1.18 deg/s on half of them with the restart).
    peaks = []
    for sc in oa.scenarios(FOLDER):
        session = oa.read_session(FOLDER, sc)
        if not all(c.ok for c in oa.check_sync(session, FOLDER, sc)):
            continue
        for name in (oa.PARENT, oa.CHILD):
            r = session.recordings[name]
            est = coahrs.estimate(r.gyr, r.acc, None, timestamps_s=session.t_s, frame="ENU", full_output=True)
            rest = est.rest
            first = int(np.argmax(rest)) if rest.any() else len(rest)
            peaks.append(float(np.degrees(np.linalg.norm(est.gyr_bias[:max(first, 1)], axis=1)).max()))
    assert len(peaks) == 12
    assert max(peaks) < 0.4, peaks
