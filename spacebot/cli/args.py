"""The command line's shared pieces: argparse types made from the library's
checks (`spacebot.core.checks`, one message form), and every flag that
several commands take, declared once (`AddSharedFlags`)."""

from __future__ import annotations

import argparse

from spacebot.config.task import MAX_PAYLOAD_MASS_KG, MODES
from spacebot.core.checks import (
    CheckGridPoints,
    CheckInteger,
    CheckNumber,
    CheckPositive,
    CheckWorkers,
)
from spacebot.core.errors import ConfigError
from spacebot.dynamics.margins import CheckMargin


class Parser(argparse.ArgumentParser):
    """argparse with defaults in the help, and one-line errors (exit 2)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line, exit 2, as for every other problem
        self.exit(2, f"spacebot: error: {message}\n")


def ArgumentType(check):
    """An argparse type from a spacebot check that raises ConfigError."""
    def parse(text):
        try:
            return check(text)
        except ConfigError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    parse.__name__ = getattr(check, "__name__", "value")
    return parse


def FlagType(check, flag: str):
    """ArgumentType of check(flag, text) for a check that takes the key first."""
    return ArgumentType(lambda text: check(flag, text))


def PayloadMass(key: str, text) -> float:
    return CheckNumber(key, text, low=0.0, high=MAX_PAYLOAD_MASS_KG)


GridPoints = ArgumentType(lambda text: CheckGridPoints(text, "--grid-points"))
PositiveNumber = FlagType(CheckPositive, "value")
Margin = ArgumentType(CheckMargin)
Workers = ArgumentType(CheckWorkers)


def Count(flag: str, low: int):
    """An argparse type of an integer >= low for flag."""
    return ArgumentType(lambda text: CheckInteger(flag, text, low))


DEFAULT_GRID_POINTS = 1000
"""The grid of a command without --grid-points (plan and simulate start there
and refine it to the accuracy target)."""

# The flags several commands share: each declared here, once.
_SHARED = {
    "grid-points": lambda p: p.add_argument(
        "--grid-points", type=GridPoints, default=DEFAULT_GRID_POINTS,
        help="grid points along the path"),
    "grid-points-or-accuracy": lambda p: p.add_argument(
        "--grid-points", type=GridPoints, default=None, metavar="N",
        help=f"plan on exactly N uniform grid points (none: {DEFAULT_GRID_POINTS}, "
        "refined where the plan's predicted base drift would exceed 1e-6 m or its "
        "path error 1e-5 m)"),
    "failed-jets": lambda p: p.add_argument(
        "--failed-jets", default=None, metavar="NAME[,NAME...]",
        help="plan as if these jets gave no force"),
    "mode": lambda p: p.add_argument(
        "--mode", choices=MODES, default=None,
        help="actuation mode (default: the task's mode, else held)"),
    "margin": lambda p: p.add_argument(
        "--margin", type=Margin, default=0.0, metavar="R",
        help="plan with (1 - R) of every actuator limit, keeping R for feedback "
        "(0 <= R < 1)"),
    "workers": lambda p: p.add_argument(
        "--workers", type=Workers, default=None, metavar="K",
        help="worker processes (>= 1; 1 runs every job here, in this process)"),
    "payload-mass": lambda p: p.add_argument(
        "--payload-mass", type=FlagType(PayloadMass, "--payload-mass"), default=None,
        metavar="KG", help="the payload's mass [kg] instead of the task's (its inertia "
        "scales with it; 0: no payload; without a payload in the task: a point mass "
        "at the end effector)"),
    "json": lambda p: p.add_argument(
        "--json", action="store_true", help="print one JSON object"),
}


def AddSharedFlags(parser: argparse.ArgumentParser, *names: str) -> None:
    """Adds the shared flags names (keys of the table above, in that order)
    to parser."""
    for name in names:
        _SHARED[name](parser)


__all__ = ["AddSharedFlags", "ArgumentType", "Count", "DEFAULT_GRID_POINTS", "GridPoints",
           "Margin", "Parser", "PositiveNumber", "Workers"]
