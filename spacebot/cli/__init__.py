"""The command line: ``python -m spacebot plan|simulate|size|check|...``."""

from spacebot.cli.app import main

__all__ = ["main"]
