"""Argument checks shared by the whole package: one rule for every public parameter.

The rule:

* a value of the wrong *type* raises ``TypeError``; a value of the right type that is out of range,
  not finite or not one of the allowed choices raises ``ValueError``;
* every message starts with the argument's name;
* ``bool`` is not a number here (``True`` is an ``int`` in Python, but ``n_points=True`` is a bug), and a
  number is not a ``bool`` (``render=1`` is rejected); NumPy scalars count as their Python kind;
* arrays must hold real numbers (``int``/``uint``/``float`` dtypes): complex values (whose imaginary part a
  cast would drop silently), ``bool``, strings and ``object`` arrays raise ``TypeError`` before anything
  uses them.

Each checker returns the value converted to its canonical Python type (``int``, ``float``, ``bool``,
``str`` or a float64 array), so a caller writes ``self.n = check_int(n, "n", low=1)``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = [
    "check_bool",
    "check_choice",
    "check_int",
    "check_real",
    "real_array",
]


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    return " and ".join(parts)


def check_int(value: Any, name: str, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an ``int`` in ``[low, high]`` (either bound optional).

    ``TypeError`` unless it is an ``int`` or NumPy integer (not ``bool``, not a float such as ``3.0``);
    ``ValueError`` if out of range.
    """
    if _is_bool(value) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name} must be an int {_range_text(low, high, False, False)}, got {v}")
    return v


def check_real(
    value: Any,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> float:
    """``value`` as a finite ``float`` within the bounds (``low_open``/``high_open`` make them strict).

    ``TypeError`` unless it is a real number (``int``, ``float`` or NumPy real scalar; not ``bool``, not
    complex, not a string); ``ValueError`` if NaN, infinite (unless ``allow_inf``) or out of range.
    """
    if _is_bool(value) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be finite, got {value!r}")
    too_low = low is not None and (v <= low if low_open else v < low)
    too_high = high is not None and (v >= high if high_open else v > high)
    if too_low or too_high:
        raise ValueError(f"{name} must be {_range_text(low, high, low_open, high_open)}, got {value!r}")
    return v


def check_bool(value: Any, name: str) -> bool:
    """``value`` as a ``bool``; ``TypeError`` for anything else (``0``/``1`` and strings included)."""
    if not _is_bool(value):
        raise TypeError(f"{name} must be a bool, got {type(value).__name__} {value!r}")
    return bool(value)


def check_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices``; ``TypeError`` unless a ``str``, ``ValueError`` otherwise.

    The ``ValueError`` lists the choices and suggests the closest one for a misspelling.
    """
    options = tuple(choices)
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, one of {options}, got {type(value).__name__} {value!r}")
    if value not in options:
        close = difflib.get_close_matches(value, options, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{name} must be one of {options}, got {value!r}{hint}")
    return value


_FLOAT64 = np.dtype(np.float64)


def real_array(
    value: Any, name: str, *, shape: tuple[int | None, ...] | None = None, finite: bool = True
) -> np.ndarray:
    """``value`` as a float64 array of real numbers.

    ``TypeError`` unless its dtype is ``int``, ``uint`` or ``float`` (complex, bool, string and object
    values are rejected); ``ValueError`` if ``shape`` is given and does not match (``None`` in ``shape``
    matches any length on that axis) or, with ``finite``, if any value is NaN or infinite.
    """
    if type(value) is np.ndarray:  # the common case, without asarray's call
        arr = value
    else:
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nested sequences
            raise TypeError(f"{name} must be an array of real numbers: {exc}") from None
    dtype = arr.dtype
    if dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers (int or float), got dtype {dtype}")
    if shape is not None and arr.shape != shape and (
        arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if dtype != _FLOAT64:
        arr = arr.astype(np.float64)
    if finite and not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got non-finite values")
    return arr
