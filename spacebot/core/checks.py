"""The one validation path for numbers, from files, the API and the command
line: every check raises `ConfigError` in one form,

    "<where>: <key> must be <requirement>, got <value>"

(or "<key> must be <requirement>: <value> is not a number" when the value
does not parse), and returns the value as the type it checked.  The command
line wraps the same checks as argparse types (`spacebot.cli.args`).
"""

from __future__ import annotations

import math
import numbers
from typing import Optional

from spacebot.core.errors import ConfigError


def _fail(key: str, requirement: str, value, where: Optional[str], parsed=True):
    prefix = f"{where}: " if where else ""
    if not parsed:
        kind = "an integer" if "integer" in requirement else "a number"
        raise ConfigError(f"{prefix}{key} must be {requirement}: {value!r} is not {kind}")
    raise ConfigError(f"{prefix}{key} must be {requirement}, got {value!r}")


def _interval(low, high, low_open, high_open) -> str:
    if low is not None and high is not None:
        return (f"in {'(' if low_open else '['}{low:g}, {high:g}"
                f"{')' if high_open else ']'}")
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def CheckNumber(key: str, value, low: Optional[float] = None,
                high: Optional[float] = None, low_open: bool = False,
                high_open: bool = False, where: Optional[str] = None,
                requirement: Optional[str] = None) -> float:
    """value (a number or its text) as a finite float within [low, high]
    (an end open where low_open/high_open); ConfigError naming key (and
    where) otherwise.  requirement: the words that replace "a finite number
    <range>" in the message."""
    bound = _interval(low, high, low_open, high_open)
    requirement = requirement or ("a finite number" + (f" {bound}" if bound else ""))
    if isinstance(value, bool):
        _fail(key, requirement, value, where)
    try:
        number = float(value)
    except (TypeError, ValueError):
        _fail(key, requirement, value, where, parsed=False)
    ok = math.isfinite(number)
    if ok and low is not None:
        ok = number > low if low_open else number >= low
    if ok and high is not None:
        ok = number < high if high_open else number <= high
    if not ok:
        _fail(key, requirement, value, where)
    return number


def CheckInteger(key: str, value, low: Optional[int] = None,
                 where: Optional[str] = None) -> int:
    """value (an integer or its text) as an int >= low; ConfigError naming
    key otherwise (2.5, True and "ten" are not integers)."""
    requirement = "an integer" if low is None else f">= {low} (an integer)"
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            _fail(key, requirement, value, where, parsed=False)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _fail(key, requirement, value, where)
    if low is not None and value < low:
        _fail(key, requirement, value, where)
    return int(value)


def CheckPositive(key: str, value, where: Optional[str] = None) -> float:
    """value as a finite float > 0 ("a positive number")."""
    return CheckNumber(key, value, low=0.0, low_open=True, where=where,
                       requirement="a positive number (> 0)")


def CheckPositiveLimit(where: str, key: str, value: Optional[float]) -> None:
    """Refuses (ConfigError) a limit that is neither None (the model's) nor a
    positive finite number."""
    if value is not None:
        CheckPositive(key, value, where)


MIN_GRID_POINTS = 2


def CheckGridPoints(value, key: str = "grid points") -> int:
    """The number of grid points: an integer >= 2 (the one rule for every
    planner, command and sweep)."""
    return CheckInteger(key, value, MIN_GRID_POINTS)


def CheckWorkers(value, key: str = "--workers") -> Optional[int]:
    """The number of worker processes: None (here, in turn) or an integer >= 1
    (1: one worker process, the same as None in results)."""
    return None if value is None else CheckInteger(key, value, 1)


__all__ = [
    "CheckGridPoints",
    "CheckInteger",
    "CheckNumber",
    "CheckPositive",
    "CheckPositiveLimit",
    "CheckWorkers",
    "MIN_GRID_POINTS",
]
