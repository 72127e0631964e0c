"""budget() / data_path() (docs/architecture.md §5)."""

import os
import subprocess
import sys

import pytest

import adherent_lite
from adherent_lite import budget, data_path, full_mode


def test_budget_default_and_full(monkeypatch):
    monkeypatch.delenv("ADHERENT_LITE_FULL", raising=False)
    assert budget(default=20_000, full=20_000_000) == 20_000
    assert not full_mode()
    monkeypatch.setenv("ADHERENT_LITE_FULL", "1")
    assert budget(default=20_000, full=20_000_000) == 20_000_000
    monkeypatch.setenv("ADHERENT_LITE_FULL", "0")
    assert budget(default=1, full=2) == 1


def test_budget_rejects_garbage(monkeypatch):
    monkeypatch.setenv("ADHERENT_LITE_FULL", "maybe")
    with pytest.raises(ValueError, match="ADHERENT_LITE_FULL must be 1 or 0"):
        budget(default=1, full=2)


def test_data_path(tmp_path, monkeypatch):
    assert data_path("README.md").is_file()
    assert data_path().is_dir()
    with pytest.raises(FileNotFoundError, match="data/README.md"):
        data_path("no_such_file.npz")
    assert not data_path("later.npz", must_exist=False).exists()
    with pytest.raises(ValueError, match="escapes the data folder"):
        data_path("..", "pyproject.toml")
    with pytest.raises(TypeError):
        data_path(3)
    monkeypatch.setenv("ADHERENT_LITE_DATA", str(tmp_path))
    (tmp_path / "x.txt").write_text("hi")
    assert data_path("x.txt") == (tmp_path / "x.txt").resolve()


def test_data_path_independent_of_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert data_path("README.md").is_file()


def test_import_is_light():
    """Importing the package must not pull pinocchio, pybullet or torch (docs/architecture.md §2)."""
    code = ("import sys, adherent_lite; heavy = {'pinocchio', 'pybullet', 'torch', 'cvxpy'} & set(sys.modules); "
            "print(','.join(sorted(heavy)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.stdout.strip() == ""
    assert adherent_lite.__version__
