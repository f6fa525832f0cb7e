"""The OpenAXES robot recordings as sessions of two sensors, their encoder truth, the sync check and
the hinge angle (used by bench/joint_accuracy.py and tests/test_body_openaxes.py).

Data: Webering, Fahnemann, Stanislawski (2023), *OpenAXES Example Robot Dataset*, LUH research data
repository, doi:10.25835/psqqs9w0, as re-packaged (IMUs resampled onto the robot's clock, 125 Hz) in
``anonymous-sup-material/ring_supplementary_material``; a copy sits in ``../shared/data/openaxes/``
(README there), never in this repository.

Layout: ``synced_imu/<scenario>/<segment>_adx.csv`` (an unnamed sample index, ``acc_x..z`` m/s²,
``gyr_x..z`` rad/s, no time column: 125 Hz) and ``groundtruth/robot-<scenario>/<segment>.csv``
(``TIME`` µs, ``QUATERNION_0..3`` [w, x, y, z] of the robot segment in the base frame), row *i* with
IMU row *i*. The IMUs ride on the forearm (``radius``) and the first wrist segment (``carpus``),
joined by a revolute joint: a hinge.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from coahrs.body import (ClockOffsetError, Session, estimate_clock_offset, hinge_axes_seel2012, read_sensors,
                         twist_angle)
from coahrs.quaternion import quat_angle, quat_conj, quat_mul, quat_rotate

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT.parent / "shared" / "data" / "openaxes"
RATE_HZ = 125.0
PARENT, CHILD = "radius", "carpus"
#: Error figures skip the first seconds (the README's baseline does the same).
SKIP_S = 5.0
#: A sensor is in sync with the robot when its rates match the encoders' within this many samples
#: at a correlation of at least SYNC_CORRELATION.
SYNC_SAMPLES = 5.0
SYNC_CORRELATION = 0.9


def data_dir(path=None) -> Optional[Path]:
    """The OpenAXES folder (``path``, ``$COAHRS_OPENAXES`` or ``../shared/data/openaxes``), or None."""
    p = Path(path or os.environ.get("COAHRS_OPENAXES") or DEFAULT)
    return p if (p / "synced_imu").is_dir() and (p / "groundtruth").is_dir() else None


def scenarios(folder) -> List[str]:
    return sorted(p.name for p in (Path(folder) / "synced_imu").iterdir() if p.is_dir())


def read_session(folder, scenario) -> Session:
    """The two IMUs of ``scenario`` as a session (one file per sensor, 125 Hz, one clock).

    The units are the README's (m/s², rad/s): the column names do not say them, and on the wrist
    IMU (``carpus``) the robot's vibration hides the slow turning of gravity, so the readers
    cannot tell the gyroscope's unit from the data and would refuse the file.
    """
    imu = Path(folder) / "synced_imu" / scenario
    return read_sensors({s: imu / f"{s}_adx.csv" for s in (PARENT, CHILD)}, rate_hz=RATE_HZ,
                        gyr_unit="rad/s", acc_unit="m/s2")


def read_truth(folder, scenario, segment) -> np.ndarray:
    """The encoders' attitude ``(N, 4)`` of a robot segment (segment → robot base)."""
    path = Path(folder) / "groundtruth" / f"robot-{scenario}" / f"{segment}.csv"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 1:5]


def rates_from_attitude(q, rate_hz) -> np.ndarray:
    """Body rates (rad/s) between consecutive attitudes, the first repeated."""
    dq = quat_mul(quat_conj(q[:-1]), q[1:])
    dq *= np.where(dq[:, :1] < 0, -1.0, 1.0)
    w = 2.0 * dq[:, 1:] * rate_hz
    return np.vstack([w[:1], w])


@dataclass
class SyncCheck:
    sensor: str
    ok: bool
    text: str


def check_sync(session: Session, folder, scenario) -> List[SyncCheck]:
    """Each IMU's angular rates against its robot segment's encoder rates (mounting-free: the
    clock offset estimator of coahrs.body): in sync where they match at ~0 offset."""
    out = []
    for s in (PARENT, CHILD):
        w = rates_from_attitude(read_truth(folder, scenario, s), RATE_HZ)
        t = session.t_s
        try:
            est = estimate_clock_offset(t, session.recordings[s].gyr, t, w[: len(t)], max_offset_s=5.0,
                                        names=(f"{s} IMU", f"{s} encoders"))
        except ClockOffsetError as exc:
            out.append(SyncCheck(s, False, str(exc).split(":")[0]))
            continue
        lag = est.offset_s * RATE_HZ
        ok = abs(lag) <= SYNC_SAMPLES and est.correlation >= SYNC_CORRELATION
        out.append(SyncCheck(s, ok, f"{s}: IMU vs encoders {lag:+.1f} samples, correlation {est.correlation:.2f}"))
    return out


def hinge_axis(q_rel, gyr_parent, gyr_child) -> np.ndarray:
    """The hinge axis in the child sensor's axes, functionally: the relative angular rate
    ``ω_child − R(q_rel)ᵀ ω_parent`` of a hinge is always along its axis, so the axis is the
    principal direction of these rates. Minimal (no weighting, no quality figure), and it needs the
    relative orientation: the bench's earlier stand-in for :func:`functional_axis`."""
    w = gyr_child - quat_rotate(quat_conj(q_rel), gyr_parent)
    ok = np.all(np.isfinite(w), axis=1)
    vals, vecs = np.linalg.eigh(w[ok].T @ w[ok])
    return vecs[:, -1]


def functional_axis(gyr_parent, gyr_child) -> np.ndarray:
    """The hinge axis in the child sensor's axes by the library's functional calibration
    (:func:`coahrs.body.hinge_axes_seel2012`, from the gyroscopes alone). Its problems are not
    raised: the robot turns the forearm about one direction only, which leaves the relative sign
    of the two axes open, and the angle's sign is taken from the encoders anyway."""
    return hinge_axes_seel2012(gyr_parent, gyr_child, rate_hz=RATE_HZ, strict=False).child_axis


def hinge_angle_errors(q_rel, q_truth_rel, gyr_parent, gyr_child, skip=int(SKIP_S * RATE_HZ), axis=None):
    """``(hinge, rotation)``: mean absolute errors (deg) after ``skip`` samples of

    - the hinge angle: the twist of ``q_rel`` about ``axis`` (in the child sensor's axes; default
      the stand-in :func:`hinge_axis`), against
      the encoders' twist about the robot's axis; the sign and zero of the angle are conventions of the
      robot no IMU can know, taken from the encoders (the sign by correlation, the zero at the first
      sample, the robot's start pose);
    - the rotation angle of ``q_rel`` against the encoders' (the README's baseline; mounting-free
      only because both IMUs sit alike on their segments, as their rates show).
    """
    if axis is None:
        axis = hinge_axis(q_rel, gyr_parent, gyr_child)
    v = q_truth_rel[:, 1:] * np.where(q_truth_rel[:, :1] < 0, -1.0, 1.0)
    _, vecs = np.linalg.eigh(v.T @ v)
    truth = twist_angle(q_truth_rel, vecs[:, -1])
    est = twist_angle(q_rel, axis)
    est = np.rad2deg(np.unwrap(np.deg2rad(est)))
    truth = np.rad2deg(np.unwrap(np.deg2rad(truth)))
    sign = 1.0 if np.corrcoef(est, truth)[0, 1] >= 0 else -1.0
    est = sign * est
    est += truth[0] - est[0]
    hinge = float(np.mean(np.abs(est[skip:] - truth[skip:])))
    rot = np.rad2deg(np.abs(quat_angle(q_rel) - quat_angle(q_truth_rel)))
    return hinge, float(np.mean(rot[skip:]))


def truth_rel(folder, scenario, n) -> np.ndarray:
    qp, qc = read_truth(folder, scenario, PARENT)[:n], read_truth(folder, scenario, CHILD)[:n]
    return quat_mul(quat_conj(qp), qc)
