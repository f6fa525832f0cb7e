"""Streaming for a session of several sensors: :class:`SessionObserver`.

One :meth:`SessionObserver.update` call per time step takes every sensor's sample and returns every
sensor's attitude; :meth:`SessionObserver.relative` gives ``conj(q_parent) ⊗ q_child`` after it.
Each sensor runs its own :class:`coahrs.Observer` (the same C function per sample as the batch
:func:`coahrs.estimate`), so a session streamed step by step equals
:meth:`coahrs.body.Session.estimate` and :meth:`coahrs.body.Session.relative_orientation` bit for
bit, and a saved :attr:`SessionObserver.state` resumes bit for bit.
"""

from __future__ import annotations

from typing import Dict, Mapping, Sequence

import numpy as np

from ..observer import Observer
from ..quaternion import quat_conj, quat_mul

__all__ = ["SessionObserver"]


class SessionObserver:
    """The single-sensor observer of every sensor of a session, stepped together.

    Parameters
    ----------
    sensors : sequence of str
        The sensors' names (e.g. :attr:`coahrs.body.Session.sensors`).
    rate_hz : float, optional
        Nominal rate; :meth:`update` uses ``1/rate_hz`` unless given ``dt_s``.
    frame, variant, **params
        As for :class:`coahrs.Observer`, the same for every sensor.

    Examples
    --------
    >>> obs = SessionObserver(session.sensors, rate_hz=session.rate_hz)
    >>> for i in range(len(session)):
    ...     obs.update({s: tuple(None if v is None else v[i] for v in session.inputs(s)) for s in obs.sensors})
    ...     knee = obs.relative("thigh_imu", "shank_imu")
    """

    def __init__(self, sensors: Sequence[str], rate_hz=None, *, frame: str = "NED", variant: str = "extended",
                 **params):
        if isinstance(sensors, str) or not hasattr(sensors, "__iter__"):
            raise ValueError(f"sensors must be a list of sensor names, got {sensors!r}")
        names = list(sensors)
        if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) < len(names):
            raise ValueError(f"sensors must be distinct, non-empty names, got sensors={names!r}")
        self._observers: Dict[str, Observer] = {
            n: Observer(rate_hz, frame=frame, variant=variant, **params) for n in names}

    @property
    def sensors(self) -> tuple:
        return tuple(self._observers)

    def _observer(self, sensor: str) -> Observer:
        if sensor not in self._observers:
            raise ValueError(f"no sensor {sensor!r} in the session (sensors: {', '.join(self._observers)})")
        return self._observers[sensor]

    def update(self, samples: Mapping, dt_s=None) -> Dict[str, np.ndarray]:
        """One time step of every sensor: ``samples`` maps each sensor to its ``(gyr, acc, mag_or_None)``
        of this step (a sensor without a sample: NaN values, which its observer skips); ``dt_s``
        the time since the previous step. Returns each sensor's attitude ``[w, x, y, z]`` after it."""
        if not isinstance(samples, Mapping):
            raise ValueError(f"samples must be a dict of sensor → (gyr, acc, mag), got {type(samples).__name__}")
        unknown = [n for n in samples if n not in self._observers]
        if unknown:
            raise ValueError(f"samples names {unknown[0]!r}, not a sensor of the session "
                             f"({', '.join(self._observers)})")
        lacking = [n for n in self._observers if n not in samples]
        if lacking:
            raise ValueError(f"samples lacks {', '.join(map(repr, lacking))}: every sensor takes each step "
                             f"(NaN values for a sensor without a sample)")
        out = {}
        for n, obs in self._observers.items():
            s = samples[n]
            if not isinstance(s, (tuple, list)) or len(s) not in (2, 3):
                raise ValueError(f"samples[{n!r}] must be (gyr, acc) or (gyr, acc, mag), got {s!r}")
            out[n] = obs.update(s[0], s[1], s[2] if len(s) == 3 else None, dt_s)
        return out

    def process(self, inputs: Mapping, *, dt_s=None) -> Dict[str, np.ndarray]:
        """A block of steps of every sensor, continuing from the current state: ``inputs`` maps each
        sensor to its ``(gyr, acc, mag_or_None)`` arrays of one length; returns ``(N, 4)`` each."""
        lacking = [n for n in self._observers if n not in inputs]
        if lacking:
            raise ValueError(f"inputs lacks {', '.join(map(repr, lacking))}: every sensor takes each step")
        lengths = {n: len(inputs[n][0]) for n in self._observers}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"inputs must be of one length, got {lengths}")
        return {n: obs.process(*inputs[n], dt_s=dt_s) for n, obs in self._observers.items()}

    @property
    def quat(self) -> Dict[str, np.ndarray]:
        """Each sensor's current attitude."""
        return {n: obs.quat for n, obs in self._observers.items()}

    def relative(self, parent: str, child: str) -> np.ndarray:
        """``conj(q_parent) ⊗ q_child`` of the current attitudes, as :func:`coahrs.relative_orientation`."""
        return quat_mul(quat_conj(self._observer(parent).quat), self._observer(child).quat)

    @property
    def state(self) -> Dict[str, dict]:
        """Every sensor's :attr:`coahrs.Observer.state`; assigning it back resumes bit for bit."""
        return {n: obs.state for n, obs in self._observers.items()}

    @state.setter
    def state(self, value: Mapping) -> None:
        if not isinstance(value, Mapping) or set(value) != set(self._observers):
            got = sorted(value) if isinstance(value, Mapping) else type(value).__name__
            raise ValueError(f"state must hold one saved state per sensor ({', '.join(self._observers)}), got {got}")
        for n, obs in self._observers.items():
            obs.state = value[n]

    def reset(self) -> None:
        """Forget every sensor's state."""
        for obs in self._observers.values():
            obs.reset()
