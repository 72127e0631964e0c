"""Committed notebooks are stripped of outputs, use the python3 kernel and are all run by pytest."""

import json
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parent.parent / "book"
NOTEBOOKS = sorted(BOOK.glob("*.ipynb"))


def test_book_has_notebooks():
    assert (BOOK / "00_preface.ipynb") in NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stripped_and_uses_python3(path):
    nb = json.loads(path.read_text())
    assert nb["metadata"].get("kernelspec", {}).get("name") == "python3", f"{path.name}: kernelspec must be python3"
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [], f"{path.name} cell {i}: committed with outputs"
            assert cell.get("execution_count") is None, f"{path.name} cell {i}: committed with an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_asserts_its_claims(path):
    """Every chapter checks what it says: at least one code cell contains an assert."""
    nb = json.loads(path.read_text())
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    assert "assert" in code, f"{path.name}: no assert in any code cell"


def test_every_notebook_is_in_the_chapter_map():
    """The chapter map (README, preface, CLI) lists every notebook of book/."""
    from adherent_lite.chapters import CHAPTERS

    listed = {c.notebook for c in CHAPTERS}
    for path in NOTEBOOKS:
        assert path.name in listed, f"{path.name}: add it to adherent_lite.chapters.CHAPTERS"
