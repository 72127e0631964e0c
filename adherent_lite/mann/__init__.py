"""Mode-Adaptive Neural Networks for trajectory generation (thesis §5.1.2, §5.4–5.5).

Taught in ``book/08_mann.ipynb``.

>>> from adherent_lite.mann import LAYOUT
>>> LAYOUT.input_size, LAYOUT.output_size
(137, 101)
"""

from __future__ import annotations

import importlib

from adherent_lite.mann.dataset import REAL_CLIPS, ClipInfo, MannDataset, build_dataset
from adherent_lite.mann.features import (HEAD_LAYOUT, LAYOUT, WINDOW_OFFSETS, WINDOW_TIMES, FeatureLayout,
                                         build_features, chest_rotations, facing_directions, feature_frames,
                                         feature_layout, future_length, planar_rotation, signed_angle, to_local,
                                         to_world)
from adherent_lite.mann.crouch import (THESIS_HEAD_TARGETS, HeadTargets, blend_head, desired_head_trajectory,
                                       head_window)
from adherent_lite.mann.head import head_features, head_positions, head_statistics

__all__ = [
    "build_features",
    "FeatureLayout",
    "LAYOUT",
    "HEAD_LAYOUT",
    "WINDOW_OFFSETS",
    "WINDOW_TIMES",
    "feature_layout",
    "feature_frames",
    "facing_directions",
    "chest_rotations",
    "planar_rotation",
    "to_local",
    "to_world",
    "future_length",
    "signed_angle",
    "head_features",
    "head_positions",
    "head_statistics",
    "HeadTargets",
    "THESIS_HEAD_TARGETS",
    "desired_head_trajectory",
    "blend_head",
    "head_window",
    "build_dataset",
    "MannDataset",
    "ClipInfo",
    "REAL_CLIPS",
]

# torch-backed modules load on first use (importing adherent_lite.mann stays light)
_LAZY = {
    "MANN": "model", "load_mann": "model", "load_pretrained_mann": "model",
    "train_mann": "train", "TrainingHistory": "train",
    "desired_trajectory": "joystick", "blend": "joystick",
    "TrajectoryGenerator": "generator", "GeneratorState": "generator",
}
__all__ += list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"adherent_lite.mann.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'adherent_lite.mann' has no attribute {name!r}")
