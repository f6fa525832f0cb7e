"""The policy for the sensors' units: what a file or an option declares, weighed against what the
data say (:mod:`coahrs.io.units`).

:func:`settle_units` is the one place that decides; the reader of a recording file
(:class:`coahrs.io.assembly.Assembler`) and the reader of per-sensor files
(:func:`coahrs.io.read_session`, after its files are on one time base) both call it.

Policy: a declared unit (column name, units row, the file's metadata, a vendor's documented
layout) that the evidence contradicts is a RecordingError with the evidence and the option that
fixes it, and so is one the data rule out (a gyroscope over 50 rad/s); an explicit option is
trusted, a contradiction only warns (UnitWarning); an undeclared unit is the evidence's where it
is clear, else a RecordingError with the evidence and the option (``gyr_unit``, ``acc_unit``): a
default unit is never taken silently.  Recordings too short or too still for any evidence are
refused alike; their units must be declared.
"""

from __future__ import annotations

import warnings
from typing import Dict, List, Mapping, Optional, Tuple

from .columns import ACC_SCALE, GROUP_TITLE, GYR_SCALE
from .errors import RecordingError, UnitWarning
from .units import assess

__all__ = ["ASSUMED", "settle_units"]

#: The ``source`` of a unit that nothing declares (the default the arrays are read in).
ASSUMED = "assumed"

# Magnetometer units the field's norm can tell apart ("a.u." and vendors' labels fit any norm).
_PHYSICAL_MAG = ("uT", "nT", "mT", "G", "mG")


class _Verdicts:
    """Where the complaints go: raised, or collected in ``problems``; warnings at ``stacklevel``
    (as for a ``warnings.warn`` in the caller of :func:`settle_units`)."""

    def __init__(self, paths, problems, stacklevel):
        self.paths, self.problems, self.stacklevel = paths, problems, stacklevel

    def complain(self, group, problem, option, error, frames=3):
        """``frames``: from here to settle_units' caller (complain, _settle, settle_units)."""
        if not error:
            warnings.warn(UnitWarning(self.paths[group], problem, option=option),
                          stacklevel=self.stacklevel + frames)
            return
        exc = RecordingError(self.paths[group], problem, option=option)
        if self.problems is None:
            raise exc
        self.problems.append(exc)


def settle_units(gyr, acc, rate_hz, t_s, mag, declared: Mapping[str, Tuple[str, str]],
                 paths: Mapping[str, str], *, problems: Optional[List[RecordingError]] = None,
                 stacklevel: int = 1) -> Tuple[Dict[str, Tuple[str, str]], dict]:
    """The units of the sensors after the evidence of the data, and that evidence.

    Parameters
    ----------
    gyr, acc : numpy.ndarray, shape (N, 3)
        The first samples (:data:`coahrs.io.assembly.RATE_STEPS`) in the units of ``declared``.
    rate_hz : float
        Nominal sampling rate.
    t_s : numpy.ndarray, shape (N,), or None
        Time stamps in seconds.
    mag : numpy.ndarray, shape (N, 3), or None
        The magnetometer in its ``declared`` unit ("unknown" where nothing says).
    declared : mapping of str to (str, str)
        ``"gyr"``, ``"acc"`` (and ``"mag"`` with ``mag``) → ``(unit, source)``: "option", where
        the file declares it ("column name", "units row", "Sensor Logger"...), or
        :data:`ASSUMED` for the default that nothing declares.
    paths : mapping of str to str
        The file of each sensor, which a complaint about it names.
    problems : list, optional
        Collects the RecordingErrors instead of raising the first (:func:`inspect_recording`);
        the units then stay as declared.
    stacklevel : int
        Of the UnitWarnings, as for a ``warnings.warn`` in the caller.

    Returns
    -------
    settled : dict of str to (str, str)
        ``"gyr"``, ``"acc"`` → ``(unit, source)``: an undeclared unit the evidence tells becomes
        ``(shown, "inferred")``, a declared one it confirms keeps its source.
    evidence : dict
        ``Recording.unit_evidence``: per sensor ``file_unit``, ``source``, ``evidence``, ``shown``.
    """
    verdicts = _Verdicts(paths, problems, stacklevel)
    findings = assess(gyr, acc, float(rate_hz), t_s, mag)
    settled = {}
    for g in ("gyr", "acc"):            # a loop, not a comprehension: its frame would count in stacklevel
        settled[g] = _settle(g, findings[g], *declared[g], verdicts)
    evidence = {g: {"file_unit": settled[g][0], "source": settled[g][1], "evidence": findings[g].evidence,
                    "shown": findings[g].unit} for g in ("gyr", "acc")}
    if "mag" in findings:
        m = findings["mag"]
        unit, source = declared.get("mag", ("unknown", "unknown"))
        if m.unit in _PHYSICAL_MAG and unit in _PHYSICAL_MAG and unit != m.unit:
            verdicts.complain("mag", f"the magnetometer is in {unit} but {m.evidence}", None, error=False, frames=2)
        evidence["mag"] = {"file_unit": unit, "source": source if unit != "unknown" else "unknown",
                           "evidence": m.evidence, "shown": m.unit}
    return settled, evidence


def _settle(group, finding, unit, source, verdicts) -> Tuple[str, str]:
    """``(unit, source)`` after the evidence (see :func:`settle_units`)."""
    title = GROUP_TITLE[group]
    shown = finding.unit
    if shown is not None:
        if shown == unit:
            return unit, ("inferred" if source == ASSUMED else source)
        if source == ASSUMED:
            return shown, "inferred"
        problem = f"the {title} is in {unit} ({source}), but the data say {shown}: {finding.evidence}"
        verdicts.complain(group, problem, (f"{group}_unit", shown), error=source != "option")
        return unit, source
    rest = [u for u in (GYR_SCALE if group == "gyr" else ACC_SCALE) if u not in finding.ruled_out]
    if not rest:
        # raw counts without a scale, or a damaged column (explore run, issue 12): no unit to suggest
        problem = (f"the {title} ({unit}, {source}) is too fast for an IMU in any unit coahrs reads "
                   f"({', '.join(GYR_SCALE)}): {finding.evidence}; raw counts? convert them to one of "
                   f"these units first")
        verdicts.complain(group, problem, None, error=source != "option")
        return unit, source
    example = finding.numbers.get("leaning") or {"gyr": "deg/s", "acc": "g"}[group]
    example = example if example in rest else rest[-1]
    if source == ASSUMED:
        # Nothing declares the unit and the data do not tell it: a default would run silently wrong.
        told = _alternatives(rest) + (f"; not {', '.join(finding.ruled_out)}" if finding.ruled_out else "")
        problem = (f"cannot tell the {title}'s unit ({told}), which neither the file nor an option declares: "
                   f"{finding.evidence}; give the unit the sensor's documentation states")
        verdicts.complain(group, problem, (f"{group}_unit", example), error=True)
    elif unit in finding.ruled_out:
        problem = f"the {title} is in {unit} ({source}), but {finding.evidence}"
        verdicts.complain(group, problem, (f"{group}_unit", example), error=source != "option")
    return unit, source


def _alternatives(units) -> str:
    """``"a, b or c"``."""
    return ", ".join(units[:-1]) + " or " + units[-1] if len(units) > 1 else units[0]
