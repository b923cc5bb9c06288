"""Atomic output: an interrupted write leaves the previous file, and no debris.

Every file spacebot writes (plans, feedforward CSV, figures, summaries) goes
through `spacebot.core.files` (a temporary file beside the target, then os.replace).
These tests interrupt the writer half-way through the data, or at the rename,
and check that the previous file is intact and no temporary file is left; an
audit of the package's source checks that nothing writes a file any other way.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

import spacebot.core.files
from spacebot.core.errors import OutputError
from spacebot.core.files import atomic_write_bytes, atomic_write_text
from spacebot.path.curves import LinePath
from spacebot.planning import MakePathProblem, Plan, PlanBdg
from spacebot.plots.common import SaveFigure

PACKAGE = Path(spacebot.core.files.__file__).resolve().parent


class _Interrupted(KeyboardInterrupt):
    """Stands for Ctrl-C (or a kill) half-way through writing."""


def _interrupt_midway(monkeypatch):
    """Makes every later atomic write stop after half of its data."""
    real_fdopen = spacebot.core.files.os.fdopen

    class HalfWriter:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()
            return False

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            self.f.flush()
            raise _Interrupted()

    monkeypatch.setattr(
        spacebot.core.files.os, "fdopen", lambda fd, mode: HalfWriter(real_fdopen(fd, mode))
    )


def _debris(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture(scope="module")
def plan(robot):
    return PlanBdg(MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
                                   60))


def _save_plan(plan, path):
    plan.Save(path)


def _save_csv(plan, path):
    plan.SaveFeedforwardCsv(path)


def _save_summary(plan, path):
    atomic_write_text(path, str(plan.Summary()))


WRITERS = {
    "plan.npz": _save_plan,
    "feedforward.csv": _save_csv,
    "summary.md": _save_summary,
}


@pytest.mark.parametrize("name", list(WRITERS))
def test_interrupted_write_keeps_the_previous_file(tmp_path, plan, name, monkeypatch):
    target = tmp_path / name
    WRITERS[name](plan, target)
    before = target.read_bytes()
    _interrupt_midway(monkeypatch)
    with pytest.raises(_Interrupted):
        WRITERS[name](plan, target)
    assert target.read_bytes() == before
    assert _debris(tmp_path) == []
    if name == "plan.npz":
        assert np.array_equal(Plan.Load(target).sdot, plan.sdot)


def test_interrupted_figure_keeps_the_previous_figure(tmp_path, monkeypatch):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    png, svg = SaveFigure(fig, tmp_path / "fig")
    before = png.read_bytes(), svg.read_bytes()
    ax.plot([0, 1], [1, 0])
    real_fdopen = spacebot.core.files.os.fdopen
    calls = []

    def fdopen(fd, mode):
        f = real_fdopen(fd, mode)
        calls.append(1)
        if len(calls) == 2:  # the SVG, after the new PNG went in
            f.write(b"<svg")
            f.close()
            raise _Interrupted()
        return f

    monkeypatch.setattr(spacebot.core.files.os, "fdopen", fdopen)
    with pytest.raises(_Interrupted):
        SaveFigure(fig, tmp_path / "fig")
    plt.close(fig)
    assert png.read_bytes() != before[0]  # the PNG was replaced whole
    assert svg.read_bytes() == before[1]  # the SVG is the previous one, whole
    assert _debris(tmp_path) == []


def test_failed_rename_is_an_output_error(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    atomic_write_text(target, "old\n")

    def fail(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(spacebot.core.files.os, "replace", fail)
    with pytest.raises(OutputError, match="summary.json.*Permission denied"):
        atomic_write_bytes(target, b"new\n")
    assert target.read_text() == "old\n"
    assert _debris(tmp_path) == []


def test_write_creates_folders_and_a_readable_file(tmp_path):
    target = tmp_path / "a" / "b" / "out.txt"
    atomic_write_text(target, "x")
    assert target.read_text() == "x" and (target.stat().st_mode & 0o444)


# Ways of writing a file other than spacebot.core.files (savefig and np.savez into an
# in-memory buffer are fine: the buffer then goes through spacebot.core.files).
FORBIDDEN = [
    r"\bopen\([^)]*['\"][wax]b?\+?['\"]",
    r"\.write_text\(",
    r"\.write_bytes\(",
    r"\.savefig\((?!\s*buffer)",
    r"np\.save(z|z_compressed|txt)?\((?!\s*(buffer|out)\b)",
    r"json\.dump\(",
    r"\.to_csv\(",
    r"shutil\.(copy|move)",
]


def test_every_write_in_the_package_goes_through_spacebot_io():
    offenders = []
    for source in sorted(PACKAGE.rglob("*.py")):
        if source.name == "io.py" and source.parent == PACKAGE:
            continue
        # Comments out; calls may continue on the next lines.
        code = "\n".join(line.split("#", 1)[0] for line in source.read_text().splitlines())
        for pattern in FORBIDDEN:
            for match in re.finditer(pattern, code):
                number = code.count("\n", 0, match.start()) + 1
                where = f"{source.relative_to(PACKAGE)}:{number}"
                offenders.append(f"{where}: {match.group(0)}")
    assert not offenders, "\n".join(offenders)
