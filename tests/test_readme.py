"""The README's quick start runs as written (it is the first code a new user copies)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_quick_start_runs(tmp_path, monkeypatch):
    text = README.read_text()
    section = text.split("## Quick start in Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README quick start", "exec"), namespace)
    assert namespace["J"].shape == (6, 38)
    assert namespace["H_sole"].shape == (4, 4)
    assert (tmp_path / "icub.html").stat().st_size > 1_000_000


def test_readme_states_the_two_commands():
    text = README.read_text()
    assert "pip install -r environment.txt -e . && jupyter lab book/" in text
    assert "\npytest\n" in text


def test_readme_chapter_map_is_the_library_one():
    """The README's chapter table is generated from adherent_lite.chapters (one source of truth)."""
    from adherent_lite.chapters import chapter_table

    assert chapter_table() in README.read_text()
