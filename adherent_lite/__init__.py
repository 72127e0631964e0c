"""adherent_lite: a runnable textbook of learning-based humanoid locomotion on iCub v2.7.

The book starts at ``book/00_preface.ipynb``; the library's map is ``docs/architecture.md``.

The package mirrors P. M. Viceconte, "Learning-based methods for planning and control of
humanoid robots" (Sapienza, 2023): one module per thesis section, each checked against an
independent library (pinocchio, torch, PyBullet, ...).

Importing the package is cheap: heavy dependencies (pinocchio, pybullet, torch) are imported
only by the submodules that need them.

>>> from adherent_lite import budget
>>> budget(default=10, full=10_000) in (10, 10_000)
True
"""

from adherent_lite.budget import budget, cache_dir, data_path, full_mode

__all__ = ["budget", "cache_dir", "data_path", "full_mode", "__version__"]
__version__ = "0.1.0"
