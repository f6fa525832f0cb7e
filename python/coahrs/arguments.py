"""Checks of numeric keyword arguments, shared by every layer: one wording for one mistake.

A bad value is a ``ValueError`` that names the argument and repeats the value, as NumPy and SciPy
do (``rate_hz must be a positive number, got rate_hz=-5``).  Booleans are refused though Python
counts them as numbers (``rate_hz=True`` is a slip, not 1 Hz), and so is text, which ``float``
would read (``"100"`` is a value not yet parsed; the command line parses its options itself).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["positive", "non_negative", "describe"]


def _number(name: str, value, need: str) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be {need}, got {name}={value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {need}, got {name}={value!r}") from None


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0, or a ValueError naming ``name``."""
    v = _number(name, value, "a positive number")
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a positive number, got {name}={value!r}")
    return v


def non_negative(name: str, value) -> float:
    """``value`` as a finite float >= 0, or a ValueError naming ``name``."""
    v = _number(name, value, "a finite number >= 0")
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {name}={value!r}")
    return v


def describe(value) -> str:
    """A short description of a bad argument for an error message: its value, or dtype and shape."""
    if isinstance(value, np.ndarray):
        return f"an array of dtype {value.dtype} shaped {value.shape}"
    text = repr(value)
    return text if len(text) <= 60 else f"{type(value).__name__} {text[:57]}..."
