"""The joints pipeline: a body model's session of sensor files to joint angles, in one call.

:func:`run_joints` is what ``coahrs joints`` and ``coahrs batch --model`` do: read the session
(:func:`coahrs.body.read_model_session`), estimate the segments' orientations and the joint angles
(:func:`coahrs.body.estimate_joints`), write the joints file (:func:`coahrs.body.write_joints_csv`),
a plot (:func:`coahrs.plotting.plot_joint_angles`) and the HTML report of the chain
(:func:`coahrs.report_chain.render_chain_report`).  It sits above :mod:`coahrs.body`, the plots and
the reports, as :mod:`coahrs.pipeline` does for one sensor.
"""

from __future__ import annotations

from pathlib import Path

from .body.joints import JointsResult, estimate_joints
from .body.joints_files import read_model_session, write_joints_csv
from .body.model import BodyModel
from .body.model_file import load_model
from .files import atomic_write
from .plotting import plot_joint_angles, save_figure
from .report_chain import render_chain_report

__all__ = ["run_joints"]


def run_joints(model, inputs, output=None, *, sensor_files=None, segments: bool = False, plot=None, report=None,
               clock="shared", read_options=None, **options) -> JointsResult:
    """``coahrs joints``: read a session, estimate its joint angles, write them (and a plot, a report).

    Parameters
    ----------
    model : BodyModel or path
        The body model, or its TOML file.
    inputs, sensor_files, clock
        As for :func:`read_model_session`.
    output : path, optional
        The joints CSV file to write (:func:`write_joints_csv`); None: write nothing.
    segments : bool
        Add the segments' quaternions to the file.
    plot : path, optional
        A PNG or SVG of the joint angles (:func:`coahrs.plotting.plot_joint_angles`).
    report : path, optional
        An HTML page of the chain in 3-D with the time slider and the joint-angle charts
        (:func:`coahrs.report_chain.render_chain_report`).
    read_options : dict, optional
        Passed to :func:`coahrs.io.read_recording` for every file (``rate_hz``, ``gyr_unit``, ...).
    **options
        Of :func:`coahrs.body.estimate_joints` (``calibration``, ``pose``, ``static_window_s``,
        ``variant``, ``frame``, parameters).

    Returns
    -------
    JointsResult
        Nothing is written when anything fails.
    """
    if not isinstance(model, BodyModel):
        model = load_model(model)
    for target in (output, plot, report):
        if target is not None and not Path(target).parent.is_dir():
            raise FileNotFoundError(2, f"folder {Path(target).parent} does not exist", str(target))
    session = read_model_session(model, inputs, sensor_files=sensor_files, clock=clock, **(read_options or {}))
    result = estimate_joints(model, session, **options)
    title = f"Joint angles: {model.name or 'body model'}"
    # Everything that can fail on the data is made before the first file is written.
    fig = page = None
    if plot is not None:
        fig = plot_joint_angles(result.t_s, {j: dict(zip(result.angle_names[j], a.T))
                                             for j, a in result.angles_deg.items()}, title=title)
    if report is not None:
        page = render_chain_report(model, result.t_s, result.segment_quat,
                                   {j: (result.angle_names[j], a) for j, a in result.angles_deg.items()},
                                   frame=result.frame, title=title).encode("utf-8")
    if output is not None:
        write_joints_csv(result, output, segments=segments)
    if fig is not None:
        save_figure(fig, plot)
    if page is not None:
        atomic_write(report, lambda fh: fh.write(page))
    return result
