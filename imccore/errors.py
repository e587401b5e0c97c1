"""The one exception type that users of :mod:`imccore` catch."""

from __future__ import annotations

import math
from typing import Any


class ParameterError(ValueError):
    """A parameter is outside its allowed range, has the wrong type, or a rule does not apply.

    Parameters
    ----------
    name : str
        The parameter's name as the user knows it (``"tau"``, ``"lam"``, ``"rule"``...).
    value : object
        The offending value.
    allowed : str
        A human-readable statement of the allowed range or values.

    Notes
    -----
    ``str(err)`` is one line, suitable for a CLI's stderr or a message beside a UI control:
    ``"tau = -1 is not allowed: must be > 0 and finite"``.
    """

    def __init__(self, name: str, value: Any, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {_show(value)} is not allowed: {allowed}")


def _show(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float, or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not _is_numpy_real(value):
        raise ParameterError(name, value, "must be a real number")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(name, value, "must be finite")
    return number


def _is_numpy_real(value: Any) -> bool:
    import numpy as np

    return isinstance(value, (np.integer, np.floating))


def check_range(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    nonzero: bool = False,
) -> float:
    """Validate a real parameter against ``[low, high]`` (or ``(low, high]`` if ``low_open``).

    Returns the value as a float. The error message states the whole allowed range.
    """
    number = check_real(name, value)
    if ((low is not None and (number < low or (low_open and number == low)))
            or (high is not None and number > high) or (nonzero and number == 0.0)):
        raise ParameterError(name, value, _range_text(low, high, low_open, nonzero))
    return number


def _range_text(low: float | None, high: float | None, low_open: bool, nonzero: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    if nonzero:
        parts.append("non-zero")
    return "must be " + " and ".join(parts) if parts else "must be finite"


def check_int(name: str, value: Any, low: int, high: int) -> int:
    """Validate an integer parameter in ``[low, high]``."""
    import numpy as np

    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ParameterError(name, value, f"must be an integer from {low} to {high}")
    if not low <= int(value) <= high:
        raise ParameterError(name, value, f"must be an integer from {low} to {high}")
    return int(value)


def check_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """Validate that ``value`` is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(name, value, "must be one of " + ", ".join(choices))
    return value
