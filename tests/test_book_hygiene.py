"""Committed notebooks are stripped of outputs, use the python3 kernel and are all run by pytest."""

import ast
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


def _cell_tree(source: str) -> ast.Module:
    """A code cell parsed as Python, its IPython magic and shell lines (``%``, ``!``) blanked."""
    return ast.parse("\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in source.splitlines()))


def executed_asserts(tree: ast.AST) -> list[ast.Assert]:
    """The assert statements a cell runs: not inside a function, lambda or class body (which may never
    be called), and not of a constant (``assert True``, ``assert "checked"``)."""
    found, stack = [], list(ast.iter_child_nodes(tree))
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Assert) and not isinstance(node.test, ast.Constant):
            found.append(node)
        stack.extend(ast.iter_child_nodes(node))
    return found


@pytest.mark.parametrize("source, n", [
    ("assert x == 1", 1), ("# assert x\nprint('assert')", 0), ("assert True\nassert 'ok'", 0),
    ("def f():\n    assert x\n", 0), ("for i in range(2):\n    assert i < 2, i", 1), ("%time assert y", 0),
    ("%matplotlib inline\nassert abs(e) < 1e-9", 1),
])
def test_executed_asserts_counts_only_real_checks(source, n):
    assert len(executed_asserts(_cell_tree(source))) == n


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_asserts_its_claims(path):
    """Every chapter checks what it says: its code cells parse and run real assert statements."""
    nb = json.loads(path.read_text())
    n = 0
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            try:
                tree = _cell_tree("".join(cell["source"]))
            except SyntaxError as err:
                pytest.fail(f"{path.name} cell {i} is not valid Python: {err}")
            n += len(executed_asserts(tree))
    assert n >= 1, f"{path.name}: no code cell runs an assert statement (comments, strings and asserts in functions do not count)"


def test_every_notebook_is_in_the_chapter_map():
    """The chapter map (README, preface, CLI) lists every notebook of book/."""
    from adherent_lite.chapters import CHAPTERS

    listed = {c.notebook for c in CHAPTERS}
    for path in NOTEBOOKS:
        assert path.name in listed, f"{path.name}: add it to adherent_lite.chapters.CHAPTERS"
