"""The simulated iCub v2.7 in PyBullet, shared by every PyBullet chapter (book/06_push_recovery.ipynb, walking).

* :mod:`adherent_lite.sim.world` — client, robot body (lumped URDF, joints mapped by name), box ground.
* :mod:`adherent_lite.sim.joint_control` — well-damped joint position control at 1 kHz.
* :mod:`adherent_lite.sim.contacts` — foot contacts, wrenches, CoPs, ZMP, links touching the ground.
* :mod:`adherent_lite.sim.icub_sim` — :class:`ICubSim`, the object the chapters use.
* :mod:`adherent_lite.sim.probes` — the push-response damping probe.

PyBullet and pinocchio are imported only when a simulator is built.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "ICubSim": "icub_sim", "UPRIGHT_FACING_X": "icub_sim", "SimSnapshot": "icub_sim",
    "JointControl": "joint_control", "DEFAULT_PD_GAINS": "joint_control", "GROUPS": "joint_control",
    "joint_groups": "joint_control",
    "FootContact": "contacts", "ContactState": "contacts",
    "postural_configuration": "posture", "POSTURAL": "posture",
    "push_response": "probes", "PushResponse": "probes",
    "PHYSICS_DT": "world", "GROUND_HALF_EXTENTS": "world", "quiet_output": "world", "load_pybullet": "world",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"adherent_lite.sim.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'adherent_lite.sim' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
