"""The chapter map of the book: notebook ↔ thesis section (used by the README, the preface and the CLI).

Taught in ``book/00_preface.ipynb``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Chapter:
    notebook: str
    sections: str
    title: str
    modules: str


CHAPTERS = (
    Chapter("00_preface.ipynb", "—", "Preface: how to run the book, notation, iCub v2.7", "robots, viz"),
    Chapter("01_rigid_bodies.ipynb", "§1.1", "Rigid-body transforms, twists, adjoints, wrenches", "rigid"),
    Chapter("02_multibody.ipynb", "§1.2", "Multibody kinematics and centroidal dynamics of iCub", "multibody, kinematics"),
    Chapter("03_lip_zmp_dcm.ipynb", "§1.3, §6.1", "LIP, ZMP, DCM; the DCM planner and controllers", "lip, control"),
    Chapter("04_backprop_from_scratch.ipynb", "§2.1", "Backpropagation from scratch", "nn_scratch"),
    Chapter("05_policy_gradients_ppo.ipynb", "§2.2", "RL basics and the PPO derivation", "rl"),
    Chapter("06_push_recovery.ipynb", "§4", "Push recovery in PyBullet with PPO", "envs, rl"),
    Chapter("07_mocap_and_retargeting.ipynb", "§5.2–5.3", "Mocap and whole-body geometric retargeting", "mocap, retarget"),
    Chapter("08_mann.ipynb", "§5.4–5.5", "Mode-Adaptive Neural Networks as a trajectory generator", "mann"),
    Chapter("09_adherent_walking.ipynb", "§6.2–6.4", "ADHERENT: learned footsteps and postural in a DCM + QP walking controller", "control, mann"),
    Chapter("10_crouching.ipynb", "§6.3, §6.4.5", "Crouching: head features, the crouch button, crouched walking", "mann, walking"),
    Chapter("A1_texture_classification.ipynb", "App. A", "Tactile texture classification with a small CNN", "texture"),
)

BOOK_DIR = Path(__file__).resolve().parent.parent / "book"


def available_chapters() -> list[Chapter]:
    """The chapters whose notebook exists in ``book/`` (the book grows chapter by chapter)."""
    return [c for c in CHAPTERS if (BOOK_DIR / c.notebook).exists()]


def chapter_table(chapters=None) -> str:
    """A Markdown table of the chapter map."""
    rows = ["| notebook | thesis | topic | library |", "|---|---|---|---|"]
    for c in chapters if chapters is not None else CHAPTERS:
        rows.append(f"| `{c.notebook}` | {c.sections} | {c.title} | `{c.modules}` |")
    return "\n".join(rows)
