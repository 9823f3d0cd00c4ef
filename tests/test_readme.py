"""The README's examples, and those of the user's guides it links (docs/missions.md), run as
written.

Every fenced ```python block of a document is executed, in the order of the file, in ONE
shared namespace (a fresh module for the test), as a reader pasting them one after another
would: the "Adding a cost term" example continues the "Using it from Python" one (it reuses
its terrain, endpoints and GA settings). A block that must not run (the multi-process
example) is fenced as ```text, shell lines as ```sh. The examples use small sizes (a 32 x 32
terrain, population 50, 100 generations, 4 seeds), so this file runs in well under a minute
on 2 CPU cores. They write under ``out/``, so the test runs in a temporary folder.
"""

from __future__ import annotations

import re
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GUIDES = (README, ROOT / "docs" / "missions.md")  # the documents whose examples run
PYTHON_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)
CI_LINE = 'pip install -e ".[dev]" && pytest'  # what .ci/run runs, verbatim


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(first line number, source)`` of every ```python block, in order."""
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in PYTHON_BLOCK.finditer(text)]


def test_readme_quick_start_and_paths():
    text = README.read_text(encoding="utf-8")
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    assert CI_LINE in quick.splitlines(), "Quick start must keep the CI line verbatim"
    # The project stands alone: no paths outside the repository (the strings are built here
    # so that a search of the repository for them finds none).
    for doc in GUIDES:
        for bad in ("../" + "shared", "/" + "work/"):
            assert bad not in doc.read_text(encoding="utf-8"), (doc.name, bad)


@pytest.mark.parametrize("doc", GUIDES, ids=lambda p: p.name)
def test_examples_run(doc, tmp_path, monkeypatch):
    blocks = python_blocks(doc.read_text(encoding="utf-8"))
    assert len(blocks) >= (2 if doc == README else 1), "expected the documented examples"
    monkeypatch.chdir(tmp_path)
    # A real module, so that classes defined in the examples (dataclasses, pytrees) have one.
    module = types.ModuleType(f"examples_{doc.stem}")
    module.__file__ = str(doc)
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for line, source in blocks:
        # Pad with blank lines so that a traceback names the document's own line numbers.
        code = compile("\n" * (line - 1) + source, str(doc), "exec")
        exec(code, module.__dict__)
