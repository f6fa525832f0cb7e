"""Body models in TOML files: :func:`load_model`, :func:`model_from_toml`, :func:`model_to_toml`,
:func:`save_model`.

The file (see ``examples/models/`` for complete ones)::

    name = "right knee"

    [[segment]]
    name = "thigh"
    sensor = "thigh_imu"                 # the sensor's name in the session

    [[segment]]
    name = "shank"
    sensor = "shank_imu"
    mounting = [1.0, 0.0, 0.0, 0.0]      # optional: sensor → segment rotation, [w, x, y, z]
    length_m = 0.42                      # optional: joint to joint, m

    [[joint]]
    name = "knee"
    parent = "thigh"
    child = "shank"
    type = "hinge"                       # "hinge", "2dof" or "ball"
    convention = "axis"                  # see coahrs.body.conventions
    axis = [0.0, 0.0, 1.0]               # a hinge's axis; a 2-DoF joint has axes = [[...], [...]]
    side = "right"                       # optional, for ISB conventions

Reading needs a TOML parser: the standard library's ``tomllib`` (Python 3.11 and later), or the
``tomli`` package where it is installed; on older Pythons without it the model is built in Python
(:class:`coahrs.body.model.BodyModel`), and :func:`model_to_toml` / :func:`save_model` work
everywhere. Every problem is a :class:`coahrs.body.model.ModelError` that starts with
``path:line:`` (the line where the TOML parser gives one, or the line of the offending entry).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from .model import BodyModel, Joint, ModelError, Segment

__all__ = ["load_model", "model_from_toml", "model_to_toml", "save_model"]

_KEYS = {
    None: ("name", "segment", "joint"),
    "segment": ("name", "sensor", "mounting", "length_m"),
    "joint": ("name", "parent", "child", "type", "convention", "axis", "axes", "side"),
}


def _toml_parser():
    """``(loads, TOMLDecodeError)`` of tomllib, else of tomli, else None."""
    try:
        import tomllib as toml  # Python 3.11+
    except ModuleNotFoundError:
        try:
            import tomli as toml  # the same parser, for older Pythons where it is installed
        except ModuleNotFoundError:
            return None
    return toml.loads, toml.TOMLDecodeError


def load_model(path) -> BodyModel:
    """The body model in the TOML file ``path``; a :class:`ModelError` naming the file (and line)
    when it cannot be read or is not a valid model; an ``OSError`` when the file cannot be opened."""
    text = Path(path).read_bytes()
    try:
        text = text.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelError(f"not a UTF-8 text file (byte {exc.start}); a model file is TOML, UTF-8", path=path) from None
    return model_from_toml(text, source=str(path))


def model_from_toml(text: str, *, source: str = "<string>") -> BodyModel:
    """The body model described by TOML ``text``; ``source`` names it in messages."""
    parser = _toml_parser()
    if parser is None:
        raise ModelError("reading a model file needs Python 3.11 or later (tomllib) or the tomli package; "
                         "or build the model in Python (coahrs.body.model.BodyModel)", path=source)
    loads, decode_error = parser
    try:
        data = loads(text)
    except decode_error as exc:
        msg = str(exc)
        m = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", msg)
        line = int(m.group(1)) if m else None
        raise ModelError(f"not valid TOML: {msg[: m.start()] if m else msg}", path=source, line=line) from None
    try:
        return _model_from_data(data)
    except ModelError as exc:
        raise ModelError(exc.problem, path=source, line=_locate(text, exc.where)) from None


def _check_keys(table, kind, index):
    known = _KEYS[kind]
    for key in table:
        if key not in known:
            what = "at the top of the file" if kind is None else f"in [[{kind}]] {index + 1}"
            raise ModelError(f"unknown key {key!r} {what}; the keys are {', '.join(known)}",
                             where=(kind, index, key))


def _tables(data, kind):
    tables = data.get(kind, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ModelError(f"{kind} must be tables written [[{kind}]], got {kind} = {tables!r}", where=(None, 0, kind))
    for k, t in enumerate(tables):
        _check_keys(t, kind, k)
    return tables


def _required(table, kind, k, key, example):
    if key not in table:
        label = f"{kind} {table['name']!r}" if isinstance(table.get("name"), str) else f"[[{kind}]] {k + 1}"
        raise ModelError(f"{label} has no {key}: give {key} = {example}", where=(kind, k, "name"))
    return table[key]


def _model_from_data(data) -> BodyModel:
    _check_keys(data, None, 0)
    segments = []
    for k, t in enumerate(_tables(data, "segment")):
        try:
            segments.append(Segment(_required(t, "segment", k, "name", '"thigh"'),
                                    _required(t, "segment", k, "sensor", '"..." (the name of its sensor)'), t.get("mounting"),
                                    t.get("length_m")))
        except ModelError as exc:
            if exc.where is None or exc.where[1] is not None:
                raise
            raise ModelError(exc.problem, where=(exc.where[0], k, exc.where[2])) from None
    joints = []
    for k, t in enumerate(_tables(data, "joint")):
        for key, example in (("name", '"knee"'), ("parent", '"thigh"'), ("child", '"shank"'),
                             ("type", '"hinge", "2dof" or "ball"')):
            _required(t, "joint", k, key, example)
        if "axis" in t and "axes" in t:
            raise ModelError(f"joint {t['name']!r} has both axis and axes: a hinge has axis = [x, y, z], a 2-DoF "
                             f"joint axes = [[x, y, z], [x, y, z]]", where=("joint", k, "axes"))
        axes = [t["axis"]] if "axis" in t else t.get("axes")
        joints.append(Joint(t["name"], t["parent"], t["child"], t["type"], t.get("convention"), axes,
                            t.get("side", "right")))
    name = data.get("name", "")
    if not isinstance(name, str):
        raise ModelError(f"name must be a string, got name = {name!r}", where=(None, 0, "name"))
    return BodyModel(tuple(segments), tuple(joints), name)


def _locate(text: str, where):
    """The 1-based line of ``where = (table, index, key)`` in ``text``: the key's line inside the
    index-th ``[[table]]`` (or the header), or None where the file is not written that way."""
    if where is None:
        return None
    kind, index, key = where
    lines = text.splitlines()
    start, end = 0, len(lines)
    if kind is not None:
        header = re.compile(r"^\s*\[\[\s*" + re.escape(kind) + r"\s*\]\]")
        heads = [i for i, ln in enumerate(lines) if header.match(ln)]
        if index is None or index >= len(heads):
            return None
        start = heads[index]
        end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
    else:
        end = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("[")), len(lines))
    keyline = re.compile(r"^\s*" + re.escape(str(key)) + r"\s*=")
    for i in range(start, end):
        if keyline.match(lines[i]):
            return i + 1
    if kind is None:  # a table of that name, e.g. a misspelt [[joints]]
        table = re.compile(r"^\s*\[\[?\s*" + re.escape(str(key)) + r"\s*\]")
        return next((i + 1 for i, ln in enumerate(lines) if table.match(ln)), None)
    return start + 1


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\t": "\\t", "\n": "\\n", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _value(v) -> str:
    if isinstance(v, str):
        # A TOML basic string: backslash, quote and the control characters (U+007F included) escaped.
        return '"' + "".join(_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                             for c in v) + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(float(v))


def model_to_toml(model: BodyModel) -> str:
    """The TOML text of ``model``; :func:`model_from_toml` of it gives back an equal model."""
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
    out = [f"name = {_value(model.name)}"]
    for s in model.segments:
        out += ["", "[[segment]]", f"name = {_value(s.name)}", f"sensor = {_value(s.sensor)}"]
        if s.mounting is not None:
            out.append(f"mounting = {_value(s.mounting)}")
        if s.length_m is not None:
            out.append(f"length_m = {_value(s.length_m)}")
    for j in model.joints:
        out += ["", "[[joint]]"] + [f"{k} = {_value(getattr(j, k))}" for k in ("name", "parent", "child", "type", "convention")]
        if j.axes is not None:
            out.append(f"axis = {_value(j.axes[0])}" if j.type == "hinge" else f"axes = {_value(j.axes)}")
        out.append(f"side = {_value(j.side)}")
    return "\n".join(out) + "\n"


def save_model(model: BodyModel, path) -> None:
    """Write ``model`` to the TOML file ``path`` (whole or not at all: a temporary file renamed)."""
    text = model_to_toml(model)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
