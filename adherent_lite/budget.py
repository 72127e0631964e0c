"""Run sizes (default vs full mode) and the location of shipped data files (``docs/architecture.md`` §5).

Taught in ``book/00_preface.ipynb``.

Notebooks write their size knobs where the reader sees them::

    n_steps = budget(default=20_000, full=20_000_000)

`budget` returns ``full`` when the environment variable ``ADHERENT_LITE_FULL`` is ``1``
(thesis-sized runs) and ``default`` otherwise (what users and CI run, a few minutes per notebook).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

FULL_ENV_VAR = "ADHERENT_LITE_FULL"
DATA_ENV_VAR = "ADHERENT_LITE_DATA"
CACHE_ENV_VAR = "ADHERENT_LITE_CACHE"
THESIS_TIMESTEPS = 20_000_000
"""Agent steps of one push-recovery training run in the thesis (§4.2.2: 20 million, about 7 days of
simulated experience): the full-mode default wherever a training run is sized."""

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"", "0", "false", "no", "off"}


def full_mode() -> bool:
    """Return True when ``ADHERENT_LITE_FULL`` asks for the thesis-sized runs.

    Raises ValueError for a value that is neither true-ish (1/true/yes/on) nor false-ish.
    """
    raw = os.environ.get(FULL_ENV_VAR, "").strip().lower()
    if raw in _TRUE:
        return True
    if raw in _FALSE:
        return False
    raise ValueError(f"{FULL_ENV_VAR} must be 1 or 0 (or true/false); got {raw!r}")


def budget(default: T, full: T) -> T:
    """Pick a run size: ``full`` in full mode (``ADHERENT_LITE_FULL=1``), else ``default``.

    >>> import os
    >>> os.environ.pop("ADHERENT_LITE_FULL", None) and None
    >>> budget(default=20_000, full=20_000_000)
    20000
    """
    return full if full_mode() else default


def _data_root() -> Path:
    override = os.environ.get(DATA_ENV_VAR)
    if override:
        return Path(override)
    return Path(__file__).resolve().parent.parent / "data"


def data_path(*parts: str, must_exist: bool = True) -> Path:
    """Absolute path of a file shipped in the repository's ``data/`` folder.

    Works from any working directory (nbmake runs each notebook in its own folder). The root can
    be moved with the environment variable ``ADHERENT_LITE_DATA``. Raises FileNotFoundError when
    ``must_exist`` and the file is absent, and ValueError for a path that escapes ``data/``.

    >>> data_path("README.md").name
    'README.md'
    """
    root = _data_root().resolve()
    if not parts:
        path = root
    else:
        for part in parts:
            if not isinstance(part, (str, os.PathLike)):
                raise TypeError(f"data_path parts must be strings; got {type(part).__name__}")
        path = root.joinpath(*parts).resolve()
    if path != root and root not in path.parents:
        raise ValueError(f"data_path {'/'.join(map(str, parts))!r} escapes the data folder {root}")
    if must_exist and not path.exists():
        raise FileNotFoundError(
            f"data file {path} not found; see data/README.md for the command that creates it"
        )
    return path


def cache_dir(*parts: str) -> Path:
    """Directory for regenerable artefacts that are not shipped (sanitized URDFs, datasets, runs).

    ``$ADHERENT_LITE_CACHE`` if set, else ``$XDG_CACHE_HOME/adherent_lite`` or
    ``~/.cache/adherent_lite``; ``parts`` are appended. The directory is not created here.
    """
    override = os.environ.get(CACHE_ENV_VAR)
    if override:
        root = Path(override)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = Path(base) / "adherent_lite"
    return root.joinpath(*parts)
