"""The README is a newcomer's page: its Python quick start runs and prints what
it says, every docs page is linked from it, every local link in it (and in the
docs pages) exists, its layout lists every module, and `help(spacebot)` lists
the public API it names."""

import os
import pydoc
import re
import subprocess
import sys
from pathlib import Path

import pytest

import spacebot

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"

# [text](target) and ![alt](target); the target up to a space or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)[^)]*\)")


def _fenced_blocks(text: str, language: str) -> list[str]:
    """The bodies of the ```language fenced blocks of a Markdown text, in order
    ("": the blocks without a language)."""
    blocks, body, info = [], None, None
    for line in text.splitlines(keepends=True):
        if body is None and line.startswith("```"):
            body, info = [], line[3:].strip()
        elif body is not None and line.rstrip() == "```":
            if info == language:
                blocks.append("".join(body))
            body = None
        elif body is not None:
            body.append(line)
    return blocks


def _local_links(page: Path) -> list[str]:
    """The targets of page's links that are files of the checkout (no URL, no
    anchor-only link), without their anchors."""
    targets = LINK.findall(page.read_text(encoding="utf-8"))
    return [t.split("#", 1)[0] for t in targets
            if not re.match(r"[a-z]+:", t) and not t.startswith("#")]


def _section(text: str, title: str) -> str:
    """The body of the '## title' section of a Markdown text."""
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


@pytest.fixture(scope="module")
def readme() -> str:
    return README.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def quick_start(readme, tmp_path_factory):
    """The first ```python block of the README, run by this Python in a fresh
    process from a folder outside the checkout: (its code, its stdout)."""
    blocks = _fenced_blocks(readme, "python")
    assert blocks, "README has no ```python block"
    code = blocks[0]
    env = dict(os.environ, MPLBACKEND="Agg")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path_factory.mktemp("quick_start"), env=env, timeout=600)
    assert run.returncode == 0, f"the README's quick start failed:\n{run.stderr}"
    return code, run.stdout


def test_quick_start_is_short_and_uses_the_public_api(quick_start):
    code, _ = quick_start
    lines = [line for line in code.splitlines() if line.strip()]
    assert len(lines) <= 15
    for name in ("spacebot.LoadTask", "spacebot.PlanPath", "spacebot.Simulate"):
        assert name in code


def test_quick_start_prints_the_reference_times(quick_start):
    _, out = quick_start
    times = dict(re.findall(r"^(bdg|convex): ([0-9.]+) s", out, flags=re.M))
    assert set(times) == {"bdg", "convex"}, out
    for method, value in times.items():
        assert abs(float(value) - 2.486) <= 1.5e-3, (method, out)
    # The nominal feedforward holds the base within a few nanometres.
    match = re.search(r"base displacement ([0-9.e+-]+) m", out)
    assert match, out
    assert 0 <= float(match.group(1)) < 1e-6


def test_readme_shows_what_the_quick_start_prints(readme, quick_start):
    """The README's output block after the quick start gives the same times and
    binding limits as the run."""
    _, out = quick_start
    shown = _fenced_blocks(readme, "")
    printed = [line for line in out.splitlines() if line.startswith(("bdg:", "convex:"))]
    assert any(all(line in block for line in printed) for block in shown), (
        f"README does not show the quick start's output:\n{out}")


def test_every_docs_page_is_linked_from_the_readme():
    linked = {os.path.normpath(t) for t in _local_links(README)}
    pages = sorted(DOCS.glob("*.md"))
    assert pages
    missing = [p.name for p in pages
               if os.path.normpath(p.relative_to(ROOT).as_posix()) not in linked]
    assert not missing, f"README does not link docs pages {missing}"


@pytest.mark.parametrize("page", [README, *sorted(DOCS.glob("*.md"))],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_local_links_exist(page):
    broken = [t for t in _local_links(page) if not (page.parent / t).exists()]
    assert not broken, f"{page.relative_to(ROOT)} links to missing files {broken}"


def test_layout_lists_every_module(readme):
    """The Layout section has one line per stage package naming all its modules."""
    layout = _section(readme, "Layout")
    packages = sorted(p.parent for p in (ROOT / "spacebot").glob("*/__init__.py"))
    assert packages
    missing = []
    for package in packages:
        line = re.search(rf"^.*spacebot/{package.name}/(.*)$", layout, flags=re.M)
        if line is None:
            missing.append(f"{package.name}/")
            continue
        listed = set(re.findall(r"\b(\w+)\.py\b", line.group(1)))
        missing += [f"{package.name}/{m.name}" for m in sorted(package.glob("*.py"))
                    if m.stem != "__init__" and m.stem not in listed]
    assert not missing, f"README's Layout lacks {missing}"


def test_help_lists_the_public_api():
    text = pydoc.render_doc(spacebot, renderer=pydoc.plaintext)
    for name in ("PlanPath", "Simulate", "CheckMotion", "SizeTasks", "LoadTask"):
        assert name in text, name
