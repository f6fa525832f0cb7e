"""coahrs: attitude and heading from gyroscope, accelerometer and magnetometer.

The complementary observer (CO) of Fourati, Manamanni, Afilal and Handrich (IEEE/ASME Trans.
Mechatronics 19(1), 2014): a Levenberg–Marquardt step turns accelerometer and magnetometer
readings into a measured attitude, and a multiplicative observer with a saturated and a linear
correction fuses it with the integrated gyroscope.  The filter runs in a C99 core; this package
is its NumPy interface.

Quaternions are ``[w, x, y, z]`` (Hamilton), rotating sensor coordinates into earth coordinates
(NED by default, or ENU); see ``docs/conventions.md``.

>>> import coahrs
>>> quat = coahrs.estimate(gyr, acc, mag, rate_hz=100.0)          # (N, 4)
>>> rpy = coahrs.euler_from_quat(quat)                           # roll, pitch, yaw in degrees

A recording file in, an orientation file out, as ``coahrs run`` does (:mod:`coahrs.pipeline`):

>>> result = coahrs.run_file("trial.hdf5", "orientation.parquet",
...                          estimation=coahrs.EstimationOptions(frame="ENU"))
>>> print(result.text)                                           # what `coahrs run` prints
"""

from . import _core
from .analysis import LoopGains, crossover_hz, loop_gains
from .frames import (
    change_frame,
    enu_to_ned,
    euler_from_quat,
    from_convention,
    from_scipy,
    ned_to_enu,
    quat_from_euler,
    to_convention,
    to_scipy,
)
from .magnetic import geomagnetic_field, inclination_from_data, mag_reference
from .metrics import attitude_errors, error_summary, rmse_deg
from .motion import dynamic_body_acceleration, linear_acceleration, odba, static_acceleration, vedba
from .observer import FRAMES, VARIANTS, Estimate, Observer, default_params, estimate, estimate_many
from .pipeline import EstimationOptions, OutputOptions, ReadOptions, run_file
from .body.relative import relative_orientation

FLAG_INITIALISED = _core.FLAG_INITIALISED
FLAG_NO_ACC = _core.FLAG_NO_ACC
FLAG_NO_MAG = _core.FLAG_NO_MAG
FLAG_BAD_GYR = _core.FLAG_BAD_GYR
FLAG_BAD_DT = _core.FLAG_BAD_DT
FLAG_SATURATED = _core.FLAG_SATURATED
FLAG_UNINITIALISED = _core.FLAG_UNINITIALISED
FLAG_REST = _core.FLAG_REST
FLAG_ACC_DISTURBED = _core.FLAG_ACC_DISTURBED
FLAG_MAG_DISTURBED = _core.FLAG_MAG_DISTURBED
FLAG_MAG_NEW_FIELD = _core.FLAG_MAG_NEW_FIELD
FLAG_GYR_SATURATED = _core.FLAG_GYR_SATURATED
FLAG_GAP = _core.FLAG_GAP
FLAG_HEADING_SET = _core.FLAG_HEADING_SET
FLAG_BIAS_CONVERGED = _core.FLAG_BIAS_CONVERGED

__version__ = "0.1.0"

__all__ = [
    "estimate",
    "run_file",
    "ReadOptions",
    "EstimationOptions",
    "OutputOptions",
    "estimate_many",
    "relative_orientation",
    "Observer",
    "default_params",
    "crossover_hz",
    "loop_gains",
    "LoopGains",
    "FRAMES",
    "VARIANTS",
    "euler_from_quat",
    "quat_from_euler",
    "to_scipy",
    "from_scipy",
    "ned_to_enu",
    "enu_to_ned",
    "change_frame",
    "to_convention",
    "from_convention",
    "inclination_from_data",
    "geomagnetic_field",
    "mag_reference",
    "attitude_errors",
    "error_summary",
    "rmse_deg",
    "FLAG_INITIALISED",
    "FLAG_NO_ACC",
    "FLAG_NO_MAG",
    "FLAG_BAD_GYR",
    "FLAG_BAD_DT",
    "FLAG_SATURATED",
    "FLAG_UNINITIALISED",
    "FLAG_REST",
    "FLAG_ACC_DISTURBED",
    "FLAG_MAG_DISTURBED",
    "FLAG_MAG_NEW_FIELD",
    "FLAG_GYR_SATURATED",
    "FLAG_GAP",
    "FLAG_HEADING_SET",
    "FLAG_BIAS_CONVERGED",
    "Estimate",
    "linear_acceleration",
    "static_acceleration",
    "dynamic_body_acceleration",
    "odba",
    "vedba",
]

