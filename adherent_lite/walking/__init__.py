"""ADHERENT end to end (thesis §6.2, §6.4): extractors, trajectory scaling, the control loop on the simulated iCub.

Taught in ``book/09_adherent_walking.ipynb``.

Modules: :mod:`~adherent_lite.walking.extract` (footstep and postural extractors, §6.4.3 scaling),
:mod:`~adherent_lite.walking.joystick` (joystick scripts and their trajectories),
:mod:`~adherent_lite.walking.controller` (the 100 Hz control stack), :mod:`~adherent_lite.walking.simulate`
(:func:`simulate_walking` and the success criterion), :mod:`~adherent_lite.walking.robustness` (Fig. 6.6, Table 6.2),
:mod:`~adherent_lite.walking.animation` (a walk replayed in meshcat with its footsteps, Fig. 6.4). PyBullet, pinocchio and torch load on first use.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "JoystickScript": "joystick", "nominal_footsteps": "joystick", "mann_trajectory": "joystick", "NOMINAL": "joystick",
    "extract_footsteps": "extract", "PosturalExtractor": "extract", "scale_footsteps": "extract",
    "WalkingController": "controller", "Gains": "controller",
    "simulate_walking": "simulate", "WalkingResult": "simulate", "walking_success": "simulate",
    "walking_source": "simulate",
    "robustness_grid": "robustness", "table_6_2": "robustness", "plan_step_and_speed": "robustness",
    "generator_nominal": "robustness",
    "walking_animation": "animation",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"adherent_lite.walking.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'adherent_lite.walking' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
