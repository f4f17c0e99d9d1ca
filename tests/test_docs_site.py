"""The manual builds: ``mkdocs build --strict`` over docs/, the API reference generated from
the docstrings (a broken link, a missing page in the nav or a docstring's unknown parameter
fails it); its pages stay within 25,000 words and say each thing once."""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the manual's pages: README.md and docs/ (not the reports homing-report writes to docs/figures/)
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PAGES += sorted((ROOT / "docs" / "reference").glob("*.md"))
WORD_BUDGET = 25_000  # issue 42: a newcomer reads the manual, not a lab notebook


def test_the_docs_site_builds_strict_with_its_api_reference(tmp_path):
    env = {
        **os.environ,
        "NO_MKDOCS_2_WARNING": "1",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    page = (tmp_path / "site" / "reference" / "loss" / "index.html").read_text()
    assert "TDConjLoss" in page and "on_divergence" in page  # generated from the docstring


def test_the_manual_fits_its_word_budget():
    words = {p.relative_to(ROOT): len(p.read_text().split()) for p in PAGES[1:]}
    total = sum(words.values())
    biggest = sorted(words.items(), key=lambda kv: -kv[1])[:5]
    assert total <= WORD_BUDGET, f"docs/ has {total} words (> {WORD_BUDGET}); largest: {biggest}"


def _blocks(page: Path) -> set[str]:
    """A page's paragraphs, list items and table rows of ≥ 8 words, whitespace-normalised."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    parts = [
        line
        for block in re.split(r"\n\s*\n", text)
        for line in (block.splitlines() if block.lstrip().startswith(("|", "-", "*")) else [block])
    ]
    return {" ".join(p.split()) for p in parts if len(p.split()) >= 8 and "|---" not in p}


def test_no_paragraph_on_two_pages():
    """One owner per fact: a paragraph, list item or table row is on one page only."""
    blocks = {p: _blocks(p) for p in PAGES}
    shared = [
        f"{a.relative_to(ROOT)} and {b.relative_to(ROOT)}: {text[:120]}"
        for a, b in itertools.combinations(PAGES, 2)
        for text in sorted(blocks[a] & blocks[b])
    ]
    assert not shared, "\n".join(shared)


def test_a_shared_paragraph_is_found(tmp_path):
    para = "The same eight words or more stand on both of these pages."
    one, two = tmp_path / "a.md", tmp_path / "b.md"
    one.write_text(f"# A\n\n{para}\n")
    two.write_text(f"# B\n\nOther text.\n\n{para}\n")
    assert _blocks(one) & _blocks(two) == {para}
