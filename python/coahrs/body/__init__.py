"""Body segments: joint-angle conventions, a body model (segments, sensors, joints), a chain simulator.

Not imported by ``import coahrs``; use ``import coahrs.body`` (or its modules) when needed.

- :mod:`coahrs.body.euler`: angles of a relative orientation (Euler/Cardan sequences, the joint
  coordinate system of Grood & Suntay, the twist about an axis);
- :mod:`coahrs.body.conventions`: named joint-angle conventions (ISB recommendations, sequences,
  hinge and 2-DoF axes) as :class:`Convention` objects;
- :mod:`coahrs.body.model`: the body model (:class:`BodyModel` of :class:`Segment` and
  :class:`Joint`), checked on creation (:class:`ModelError`);
- :mod:`coahrs.body.model_file`: the model as a TOML file (``examples/models/``);
- :mod:`coahrs.body.movements` and :mod:`coahrs.body.sim_chain`: simulated sessions of a chain
  (gait, reaching, pendulum, varied movement) with exact segment, sensor and joint truth
  (:func:`simulate_chain`);
- :mod:`coahrs.body.session`: several sensors' recordings on one time base (:class:`Session`,
  :func:`read_sensors`, :func:`session_from_recordings`), with the clock offsets between sensors
  from their angular rates (:mod:`coahrs.body.clock_offset`), vendors' exports of several devices
  (:mod:`coahrs.body.device_exports`: a folder of Xsens MT Manager files, a Shimmer Consensys
  CSV); :mod:`coahrs.body.session_observer`:
  the session streamed one time step at a time (:class:`SessionObserver`);
- :mod:`coahrs.body.alignment`: sensor-to-segment alignment as one type (:class:`SegmentAlignment`),
  given by the user or by the model (:func:`alignment_given`, :func:`model_alignments`);
- :mod:`coahrs.body.static_pose`: alignment from a static pose (:func:`static_pose_alignment`,
  :func:`vertical_alignment`, :func:`find_still`, :func:`pose_orientation`);
- :mod:`coahrs.body.joint_axes`: functional calibration of a hinge from the gyroscopes
  (:func:`hinge_axes_seel2012`);
- :mod:`coahrs.body.two_dof_axes`: the two axes of a 2-DoF joint from the gyroscopes and the
  sensors' orientations (:func:`two_dof_axes_laidig2022`);
- :mod:`coahrs.body.calibrate`: every segment's alignment by one choice per segment (the model's,
  given, static pose, functional; :func:`calibrate_segments`);
- :mod:`coahrs.body.joints`: joint angles of a session in one call (:func:`estimate_joints`,
  :class:`JointsResult`); :mod:`coahrs.body.joints_observer`: streamed (:class:`JointsObserver`);
- :mod:`coahrs.body.joints_files`: a session's files matched to a model's sensors, the joints file
  and its summary (:func:`read_model_session`, :func:`write_joints_csv`, :func:`joints_summary`);
  what ``coahrs joints`` does in one call is :func:`coahrs.joints_pipeline.run_joints`.

A joint's relative orientation is ``conj(q_parent) ⊗ q_child`` of its two *segments* (Hamilton,
scalar first), i.e. the child's axes in the parent's axes; segment axes follow the ISB: X anterior,
Y superior, Z to the right.
"""

from .alignment import CalibrationError, SegmentAlignment, alignment_given, model_alignments
from .conventions import ISB, SIDES, Convention, convention, convention_names, joint_angles
from .euler import SEQUENCES, angles_from_quat, grood_suntay, quat_from_angles, quat_from_grood_suntay, twist_angle
from .model import JOINT_TYPES, BodyModel, Joint, ModelError, Segment
from .model_file import load_model, model_from_toml, model_to_toml, save_model
from .movements import MOVEMENTS
from .sim_chain import ChainRecording, MagDisturbance, simulate_chain
from .clock_offset import ClockOffset, ClockOffsetError, estimate_clock_offset
from .session import Session, SessionError, read_sensors, session_from_recordings, sensor_prefixes
from .session_observer import SessionObserver
from .joint_axes import HingeAxes, hinge_axes_seel2012
from .two_dof_axes import TwoDofAxes, two_dof_axes_laidig2022
from .static_pose import POSES, find_still, pose_orientation, static_pose_alignment, vertical_alignment
from .calibrate import CALIBRATIONS, POSE_NAMES, CalibrationChoiceError, calibrate_segments
from .joints import JointsResult, estimate_joints, model_joint_angles
from .joints_observer import JointsObserver
from .joints_files import joints_summary, read_model_session, write_joints_csv

__all__ = [
    "ISB",
    "SIDES",
    "SEQUENCES",
    "Convention",
    "convention",
    "convention_names",
    "joint_angles",
    "angles_from_quat",
    "quat_from_angles",
    "grood_suntay",
    "quat_from_grood_suntay",
    "twist_angle",
    "JOINT_TYPES",
    "BodyModel",
    "Segment",
    "Joint",
    "ModelError",
    "load_model",
    "save_model",
    "model_from_toml",
    "model_to_toml",
    "MOVEMENTS",
    "ChainRecording",
    "MagDisturbance",
    "simulate_chain",
    "ClockOffset",
    "ClockOffsetError",
    "estimate_clock_offset",
    "Session",
    "SessionError",
    "read_sensors",
    "session_from_recordings",
    "sensor_prefixes",
    "SessionObserver",
    "CalibrationError",
    "SegmentAlignment",
    "alignment_given",
    "model_alignments",
    "POSES",
    "find_still",
    "pose_orientation",
    "static_pose_alignment",
    "vertical_alignment",
    "HingeAxes",
    "hinge_axes_seel2012",
    "TwoDofAxes",
    "two_dof_axes_laidig2022",
    "CALIBRATIONS",
    "POSE_NAMES",
    "CalibrationChoiceError",
    "calibrate_segments",
    "JointsResult",
    "estimate_joints",
    "model_joint_angles",
    "JointsObserver",
    "read_model_session",
    "write_joints_csv",
    "joints_summary",
]
