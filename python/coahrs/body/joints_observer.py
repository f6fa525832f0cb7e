"""Joint angles streamed one time step at a time: :class:`JointsObserver`.

A :class:`coahrs.body.SessionObserver` of the model's sensors, each sensor's attitude turned by its
segment's alignment, the joints' angles read as :func:`coahrs.body.estimate_joints` reads them (the
same functions on one row), so a session streamed step by step equals ``estimate_joints`` with the
same alignments bit for bit, and a saved :attr:`JointsObserver.state` resumes bit for bit.
The alignments come from a calibration done before (a :attr:`JointsResult.alignments`, or
:func:`coahrs.body.model_alignments` keyed by segment): a stream has no future to calibrate on.
"""

from __future__ import annotations

from typing import Dict, Mapping

import numpy as np

from .joint_constraints import chain_layout, joint_constraints
from .joints import check_alignments, model_joint_angles
from .model import BodyModel
from .session_observer import SessionObserver
from ..joint_heading import ChainObserver

__all__ = ["JointsObserver"]


class JointsObserver:
    """Segment orientations and joint angles of a body model, one update per time step.

    Parameters
    ----------
    model : BodyModel
    alignments : dict of str → SegmentAlignment
        One per segment, by segment name (e.g. :attr:`coahrs.body.JointsResult.alignments`).
    rate_hz : float, optional
        Nominal rate; :meth:`update` uses ``1/rate_hz`` unless given ``dt_s``.
    constraints : "auto", dict or None
        The joints' heading constraints: a :attr:`JointsResult.constraints` (the same numbers as
        that ``estimate_joints`` bit for bit), ``"auto"`` (the default: the hinge and 2-DoF joints
        whose axes the alignments fix, and every other one with its axes estimated on the fly,
        ``estimate_axes``: a hinge's from the two gyroscopes in the C chain, a 2-DoF joint's from
        the last 30 s, in the chain too) or None (every sensor alone). With any constraint the
        sensors run as one C chain (:class:`coahrs.joint_heading.ChainObserver`).
    frame, variant, **params
        As for :class:`coahrs.Observer`, the same for every sensor (a variant that streams:
        ``"extended"`` or ``"paper"``).

    Examples
    --------
    >>> obs = JointsObserver(model, result.alignments, frame="ENU")
    >>> for i in range(len(session)):
    ...     angles = obs.update({s: tuple(None if v is None else v[i] for v in session.inputs(s))
    ...                          for s in model.sensors}, dt_s=dt[i])
    ...     knee = angles["knee"]             # (dof,) degrees
    """

    def __init__(self, model: BodyModel, alignments, rate_hz=None, *, constraints="auto", frame: str = "NED",
                 variant: str = "extended", **params):
        if not isinstance(model, BodyModel):
            raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
        self.model = model
        self.alignments = check_alignments(model, alignments)
        if isinstance(constraints, str) and constraints == "auto":
            constraints = joint_constraints(model, self.alignments)
        elif constraints is not None and not isinstance(constraints, Mapping):
            raise ValueError(f"constraints must be 'auto', None or a JointsResult's constraints, got {constraints!r}")
        self.constraints = dict(constraints or {})
        self._chain = None
        if any(v is not None for v in self.constraints.values()):
            self._order, parents, joints = chain_layout(model, self.constraints)
            self._chain = ChainObserver(parents, joints, rate_hz, frame=frame, variant=variant, **params)
        self._sensors = SessionObserver(model.sensors, rate_hz, frame=frame, variant=variant, **params)

    @property
    def sensors(self) -> tuple:
        return self._sensors.sensors

    def _segments_of(self, sensor_quat: Mapping) -> Dict[str, np.ndarray]:
        return {s.name: self.alignments[s.name].segment_quat(np.atleast_2d(sensor_quat[s.sensor]))
                for s in self.model.segments}

    def update(self, samples: Mapping, dt_s=None) -> Dict[str, np.ndarray]:
        """One time step of every sensor (``samples`` as for :meth:`SessionObserver.update`);
        returns each joint's angles ``(dof,)`` (deg) after it."""
        if self._chain is None:
            self._sensors.update(samples, dt_s)
            return self.angles
        rows = [tuple(samples[s]) + (None,) * (3 - len(samples[s])) for s in self._order]
        mag = None if any(r[2] is None for r in rows) else [r[2] for r in rows]
        self._chain.update([r[0] for r in rows], [r[1] for r in rows], mag, dt_s)
        return self.angles

    def process(self, inputs: Mapping, *, dt_s=None) -> Dict[str, np.ndarray]:
        """A block of steps (``inputs`` as for :meth:`SessionObserver.process`), continuing from the
        current state; returns each joint's angles ``(N, dof)``."""
        if self._chain is None:
            return model_joint_angles(self.model, self._segments_of(self._sensors.process(inputs, dt_s=dt_s)))
        arrs = [inputs[s] for s in self._order]
        stack = lambda k: np.stack([np.asarray(a[k], dtype=float) for a in arrs], axis=1)  # noqa: E731
        mag = None if any(len(a) < 3 or a[2] is None for a in arrs) else stack(2)
        est = self._chain.process(stack(0), stack(1), mag, dt_s=dt_s)
        quat = {s: est.quat[:, i] for i, s in enumerate(self._order)}
        return model_joint_angles(self.model, self._segments_of(quat))

    @property
    def segment_quat(self) -> Dict[str, np.ndarray]:
        """Each segment's current orientation ``(4,)`` (segment → earth)."""
        return {k: q[0] for k, q in self._segments_of(self._current()).items()}

    @property
    def angles(self) -> Dict[str, np.ndarray]:
        """Each joint's current angles ``(dof,)`` (deg)."""
        return {k: a[0] for k, a in model_joint_angles(self.model, self._segments_of(self._current())).items()}

    def _current(self):
        if self._chain is None:
            return self._sensors.quat
        return {s: self._chain.quat[i] for i, s in enumerate(self._order)}

    @property
    def state(self) -> Dict[str, dict]:
        """Every sensor's saved observer state (with constraints: the chain's); assigning it back
        resumes bit for bit."""
        return self._sensors.state if self._chain is None else {"chain": self._chain.state}

    @state.setter
    def state(self, value) -> None:
        if self._chain is None:
            self._sensors.state = value
        elif not isinstance(value, Mapping) or "chain" not in value:
            raise ValueError("state must be a JointsObserver.state of a chain ({'chain': ...})")
        else:
            self._chain.state = value["chain"]

    def reset(self) -> None:
        """Forget every sensor's state."""
        self._sensors.reset()
        if self._chain is not None:
            self._chain.reset()
