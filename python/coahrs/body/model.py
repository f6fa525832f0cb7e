"""A body model: segments in a tree, a sensor on each, joints between parent and child segments.

>>> from coahrs.body.model import BodyModel, Segment, Joint
>>> knee = BodyModel(
...     segments=(Segment("thigh", sensor="thigh_imu"), Segment("shank", sensor="shank_imu")),
...     joints=(Joint("knee", parent="thigh", child="shank", type="hinge", convention="axis",
...                   axes=((0.0, 0.0, 1.0),)),),
...     name="right knee")
>>> knee.root, knee.order()
('thigh', ('thigh', 'shank'))

A joint has a type, ``"hinge"`` (1 DoF), ``"2dof"`` (e.g. elbow flexion + pronation, a universal
joint) or ``"ball"`` (3 DoF), and an angle convention of :mod:`coahrs.body.conventions` whose number
of angles is the type's degrees of freedom: a hinge takes ``"axis"`` (with its axis) or one letter
(``"Z"``), a 2-DoF joint ``"axes"`` (with its two axes) or two letters (``"ZY"``), a ball joint an
ISB name (``"knee"``, ``"shoulder"``…) or three letters (``"ZXY"``). Axes are unit vectors in the
segments' axes (ISB: X anterior, Y superior, Z to the right): a hinge's axis is the same line in
both segments; a 2-DoF joint's first axis is fixed in the parent, its second in the child.

A sensor's ``mounting``, where known, is the rotation from the sensor's axes to its segment's axes
(``[w, x, y, z]``): ``q_segment = q_sensor ⊗ conj(mounting)``.

Every problem is a :class:`ModelError` (a ``ValueError``) that says what to change. The file form
is :mod:`coahrs.body.model_file`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from .conventions import SIDES, convention

__all__ = ["JOINT_TYPES", "ModelError", "Segment", "Joint", "BodyModel"]

#: Joint types and their degrees of freedom.
JOINT_TYPES = {"hinge": 1, "2dof": 2, "ball": 3}

_HINT = {
    1: "a hinge takes 'axis' (with its axis) or one axis letter such as 'Z'",
    2: "a 2-DoF joint takes 'axes' (with its two axes) or two axis letters such as 'ZY'",
    3: "a ball joint takes an ISB joint name such as 'knee' or a sequence of three letters such as 'ZXY'",
}


class ModelError(ValueError):
    """A body model that cannot be used: ``path:line: problem`` where the file and line are known.

    A ``ValueError``, so that the pipeline's :func:`coahrs.errors.classify` takes it for an input
    error (exit status 1), as it does a :class:`coahrs.io.RecordingError`.

    Attributes
    ----------
    problem : str
        What is wrong and what to do, without the location.
    path : str or None
        The model file.
    line : int or None
        Its line (1-based).
    where : tuple or None
        ``(table, index, key)`` of the offending entry (``("joint", 0, "child")``), for a file
        reader to turn into a line.
    """

    def __init__(self, problem, *, path=None, line=None, where=None):
        self.problem = str(problem)
        self.path = None if path is None else str(path)
        self.line = line
        self.where = where
        prefix = "" if self.path is None else (f"{self.path}:{line}: " if line is not None else f"{self.path}: ")
        super().__init__(prefix + self.problem)

    def __reduce__(self):
        return (_rebuild, (self.problem, self.path, self.line, self.where))


def _rebuild(problem, path, line, where):
    return ModelError(problem, path=path, line=line, where=where)


def _name(value, what, where) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ModelError(f"{what} must be a non-empty string, got {value!r}", where=where)
    return value


def _unit_vectors(value, what, where):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)) \
            or np.any(np.linalg.norm(arr, axis=1) < 1e-9):
        raise ModelError(f"{what} must be finite non-zero 3-vectors such as [0, 0, 1], got {value!r}", where=where)
    return tuple(tuple(float(x) for x in _unit_rows(row)) for row in arr)


def _unit_rows(v):
    """``v / |v|``, left as it is where already of unit norm to round-off (so that writing a model
    and reading it back gives the same numbers)."""
    n = np.linalg.norm(v)
    return v if abs(n - 1.0) <= 4e-16 else v / n


@dataclass(frozen=True)
class Segment:
    """A body segment and the sensor strapped to it.

    Attributes
    ----------
    name : str
    sensor : str
        The sensor's name (unique in the model; a session's recordings are matched by it).
    mounting : (4,) tuple or None
        Sensor → segment rotation ``[w, x, y, z]`` where known (normalised on creation).
    length_m : float or None
        The segment's length (m) from its joint to its child's (along its −Y) where known: the
        chain report draws it so long.
    """

    name: str
    sensor: str
    mounting: Optional[Tuple[float, float, float, float]] = None
    length_m: Optional[float] = None

    def __post_init__(self):
        if self.length_m is not None:
            try:
                length = float(self.length_m)
            except (TypeError, ValueError):
                length = float("nan")
            if isinstance(self.length_m, bool) or not (np.isfinite(length) and length > 0):
                raise ModelError(f"segment {self.name!r}: length_m must be a finite length > 0 (m), "
                                 f"got {self.length_m!r}", where=("segment", None, "length_m"))
            object.__setattr__(self, "length_m", length)
        if self.mounting is not None:
            try:
                q = np.asarray(self.mounting, dtype=float)
            except (TypeError, ValueError):
                q = None
            if q is None or q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
                raise ModelError(f"segment {self.name!r}: mounting must be a finite non-zero quaternion "
                                 f"[w, x, y, z], got {self.mounting!r}", where=("segment", None, "mounting"))
            object.__setattr__(self, "mounting", tuple(float(x) for x in _unit_rows(q)))


@dataclass(frozen=True)
class Joint:
    """A joint between a parent and a child segment.

    Attributes
    ----------
    name, parent, child : str
        The joint's name and its two segments' names.
    type : {"hinge", "2dof", "ball"}
    convention : str
        A name of :func:`coahrs.body.conventions.convention` with as many angles as the type has
        degrees of freedom.
    axes : tuple of 3-tuples, optional
        Hinge: ``(axis,)``; 2-DoF: ``(parent's axis, child's axis)``, in segment axes; required by
        the conventions ``"axis"`` and ``"axes"``, else optional (they must then be the
        convention's own axes). Normalised on creation.
    side : {"right", "left"}
        The limb, for ISB conventions.
    """

    name: str
    parent: str
    child: str
    type: str
    convention: Optional[str]
    axes: Optional[Tuple[Tuple[float, float, float], ...]] = None
    side: str = "right"

    @property
    def dof(self) -> int:
        return JOINT_TYPES[self.type]

    def angle_convention(self):
        """The joint's :class:`coahrs.body.conventions.Convention`."""
        own = self.convention in ("axis", "axes")
        return convention(self.convention, axes=self.axes if own else None, side=self.side)


def _check_joint(j: Joint, k: int) -> Joint:
    """The joint with its axes normalised, or a ModelError naming what is wrong with it."""
    at = lambda key: ("joint", k, key)  # noqa: E731
    name = _name(j.name, f"joint {k + 1}: name", at("name"))
    label = f"joint {name!r}"
    for key in ("parent", "child"):
        _name(getattr(j, key), f"{label}: {key}", at(key))
    if j.type not in JOINT_TYPES:
        raise ModelError(f"{label}: unknown type {j.type!r}; the types are 'hinge' (1 DoF), '2dof' and 'ball' (3 DoF)",
                         where=at("type"))
    dof = JOINT_TYPES[j.type]
    if j.convention is None or (isinstance(j.convention, str) and not j.convention.strip()):
        raise ModelError(f"{label} has no convention: give one ({_HINT[dof]})", where=at("name"))
    if j.side not in SIDES:
        raise ModelError(f"{label}: side must be 'right' or 'left', got {j.side!r}", where=at("side"))
    count = {"hinge": 1, "2dof": 2}.get(j.type)
    axes = None
    if j.axes is not None:
        if count is None:
            raise ModelError(f"{label}: a ball joint has no joint axes; remove them", where=at("axes"))
        axes = _unit_vectors(j.axes, f"{label}: axes", at("axes"))
        if len(axes) != count:
            want = "one axis (axis = [x, y, z])" if count == 1 else "two axes (axes = [[parent's], [child's]])"
            raise ModelError(f"{label}: a {j.type} joint has {want}, got {len(axes)}", where=at("axes"))
    own = j.convention in ("axis", "axes")
    if own and axes is None:
        key = "axis = [x, y, z]" if j.convention == "axis" else "axes = [[x, y, z], [x, y, z]]"
        raise ModelError(f"{label}: convention {j.convention!r} needs the joint's axes: give {key}", where=at("convention"))
    try:
        conv = convention(j.convention, axes=axes if own else None, side=j.side)
    except ValueError as exc:
        raise ModelError(f"{label}: {exc}", where=at("convention")) from None
    if conv.dof != dof:
        raise ModelError(f"{label} is a {j.type} ({dof} angle{'s' if dof > 1 else ''}) but convention "
                         f"{j.convention!r} gives {conv.dof}: {_HINT[dof]}", where=at("convention"))
    if axes is not None and not own and not np.allclose(axes, conv.axes, atol=1e-6):
        raise ModelError(f"{label}: axes {list(map(list, axes))} are not those of convention {j.convention!r} "
                         f"({[list(a) for a in conv.axes]}); use convention "
                         f"{'axis' if count == 1 else 'axes'!r} for axes of your own", where=at("axes"))
    return Joint(name, j.parent, j.child, j.type, j.convention, axes, j.side)


@dataclass(frozen=True)
class BodyModel:
    """Segments in a tree, a sensor on each, joints between them; checked on creation.

    Attributes
    ----------
    segments : tuple of Segment
    joints : tuple of Joint
        Exactly one segment (the root) is no joint's child; every other is the child of one.
    name : str
    """

    segments: Tuple[Segment, ...]
    joints: Tuple[Joint, ...] = ()
    name: str = ""
    _parent_joint: dict = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "joints", tuple(_check_joint(j, k) for k, j in enumerate(self.joints)))
        self._check_segments()
        object.__setattr__(self, "_parent_joint", self._check_tree())

    def _check_segments(self):
        if not self.segments:
            raise ModelError("the model has no segments: give at least one (name and sensor)")
        seen, sensors = set(), {}
        for k, s in enumerate(self.segments):
            if not isinstance(s, Segment):
                raise ModelError(f"segment {k + 1} must be a Segment, got {type(s).__name__}")
            _name(s.name, f"segment {k + 1}: name", ("segment", k, "name"))
            _name(s.sensor, f"segment {s.name!r}: sensor", ("segment", k, "sensor"))
            if s.name in seen:
                raise ModelError(f"two segments are called {s.name!r}; segment names must be unique",
                                 where=("segment", k, "name"))
            if s.sensor in sensors:
                raise ModelError(f"segments {sensors[s.sensor]!r} and {s.name!r} both carry sensor {s.sensor!r}; "
                                 f"each segment has a sensor of its own", where=("segment", k, "sensor"))
            seen.add(s.name)
            sensors[s.sensor] = s.name
        names = [j.name for j in self.joints]
        for k, n in enumerate(names):
            if n in names[:k]:
                raise ModelError(f"two joints are called {n!r}; joint names must be unique", where=("joint", k, "name"))

    def _check_tree(self) -> dict:
        seg = {s.name: s for s in self.segments}
        by_sensor = {s.sensor: s.name for s in self.segments}
        parent_joint = {}
        for k, j in enumerate(self.joints):
            for key in ("parent", "child"):
                value = getattr(j, key)
                if value in seg:
                    continue
                hint = (f"; {value!r} is the sensor of segment {by_sensor[value]!r}, and joints connect segments"
                        if value in by_sensor else f" (segments: {', '.join(seg)})")
                raise ModelError(f"joint {j.name!r}: {key} {value!r} is not a segment of the model{hint}",
                                 where=("joint", k, key))
            if j.parent == j.child:
                raise ModelError(f"joint {j.name!r} connects segment {j.parent!r} to itself", where=("joint", k, "child"))
            if j.child in parent_joint:
                other = parent_joint[j.child]
                raise ModelError(f"segment {j.child!r} is the child of two joints, {other.name!r} and {j.name!r}; "
                                 f"in a tree each segment has one parent", where=("joint", k, "child"))
            parent_joint[j.child] = j
        for start in seg:
            path, s = [start], start
            while s in parent_joint:
                s = parent_joint[s].parent
                if s in path:
                    loop = path[path.index(s):] + [s]
                    loop.reverse()  # parent → child order
                    joints = [parent_joint[c].name for c in loop[1:]]
                    k = next(i for i, j in enumerate(self.joints) if j.name == joints[-1])
                    raise ModelError(f"the joints form a loop: {' → '.join(loop)} (joints {', '.join(map(repr, joints))}); "
                                     f"a body model is a tree", where=("joint", k, "child"))
                path.append(s)
        roots = [s for s in seg if s not in parent_joint]
        if len(roots) > 1:
            k = next(i for i, s in enumerate(self.segments) if s.name == roots[1])
            raise ModelError(f"the model has {len(roots)} roots (segments that are no joint's child): "
                             f"{', '.join(map(repr, roots))}; a body model is one tree: connect them with joints",
                             where=("segment", k, "name"))
        return parent_joint

    @property
    def root(self) -> str:
        """The segment that is no joint's child."""
        return next(s.name for s in self.segments if s.name not in self._parent_joint)

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise ValueError(f"no segment {name!r} in the model (segments: {', '.join(s.name for s in self.segments)})")

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise ValueError(f"no joint {name!r} in the model (joints: {', '.join(j.name for j in self.joints) or 'none'})")

    def parent_joint(self, segment: str) -> Optional[Joint]:
        """The joint whose child is ``segment`` (None for the root)."""
        self.segment(segment)
        return self._parent_joint.get(segment)

    def children(self, segment: str) -> Tuple[Joint, ...]:
        """The joints whose parent is ``segment``, in model order."""
        self.segment(segment)
        return tuple(j for j in self.joints if j.parent == segment)

    def order(self) -> Tuple[str, ...]:
        """Segment names, every parent before its children (depth first from the root)."""
        out, stack = [], [self.root]
        while stack:
            s = stack.pop()
            out.append(s)
            stack.extend(j.child for j in reversed(self.children(s)))
        return tuple(out)

    @property
    def sensors(self) -> Tuple[str, ...]:
        """Sensor names, in segment order."""
        return tuple(s.sensor for s in self.segments)

    def check_sensors(self, available) -> None:
        """A ModelError naming the model's sensors that are not in ``available`` (e.g. a session's)."""
        available = list(available)
        missing = [s for s in self.sensors if s not in available]
        if missing:
            raise ModelError(f"the model names sensor{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}, "
                             f"which the recordings do not have (they have: {', '.join(map(repr, available)) or 'none'})")
