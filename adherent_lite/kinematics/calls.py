"""Stateless kinematics calls on the fast path, with the API of the from-scratch tree.

:class:`PinocchioKinematics` answers ``jacobian(H_base, s, frame)`` and the other calls of
:class:`adherent_lite.multibody.KinematicTree` (same names, conventions and errors) with one
:meth:`Kinematics.update` and one query each. Taught in ``book/02_multibody.ipynb``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from adherent_lite import floating_base
from adherent_lite.kinematics.state import Kinematics


class PinocchioKinematics:
    """The stateless calls of :class:`~adherent_lite.multibody.KinematicTree` (same names, conventions
    and errors) on the fast path: each call is one :meth:`Kinematics.update` and one query.

    Convenient for a single quantity at a configuration; when several are needed at the same
    configuration, update a :class:`Kinematics` once instead (``self.kinematics`` is the one used here).
    """

    def __init__(self, model, joint_names: Sequence[str] | None = None):
        self.kinematics = Kinematics(model, joint_names)
        self.model = model
        self.joint_names, self.frame_names = self.kinematics.joint_names, self.kinematics.frame_names
        self.n_joints, self.mass, self.gravity = self.kinematics.n_joints, self.kinematics.mass, self.kinematics.gravity

    @classmethod
    def from_robot(cls, robot) -> PinocchioKinematics:
        """Stateless fast path for a robot object exposing ``robot.model`` and ``robot.joint_names``."""
        return cls(robot.model, robot.joint_names)

    @classmethod
    def from_model(cls, model, joint_names: Sequence[str] | None = None) -> PinocchioKinematics:
        return cls(model, joint_names)

    def forward_kinematics(self, H_base, s, frame: str) -> np.ndarray:
        """ᴵH_F (Eq. 1.2.18); :meth:`Kinematics.frame_pose`."""
        self.kinematics.frame_index(frame)  # name errors before configuration errors, as the tree
        return self.kinematics.update(H_base, s).frame_pose(frame)

    def forward_kinematics_all(self, H_base, s) -> np.ndarray:
        """(n_frames, 4, 4) poses in ``frame_names`` order; :meth:`Kinematics.frame_poses`."""
        return self.kinematics.update(H_base, s).frame_poses()

    def jacobian(self, H_base, s, frame: str, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) frame Jacobian (Eqs. 1.2.22-1.2.24); :meth:`Kinematics.jacobian`."""
        floating_base.check_system_representation(representation)
        self.kinematics.frame_index(frame)
        return self.kinematics.update(H_base, s).jacobian(frame, representation)

    def com(self, H_base, s) -> np.ndarray:
        """x_CoM (Eq. 1.2.33); :meth:`Kinematics.com`."""
        return self.kinematics.update(H_base, s).com()

    def centroidal_momentum_matrix(self, H_base, s, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) J_CMM (Eq. 1.2.34); :meth:`Kinematics.centroidal_momentum_matrix`."""
        floating_base.check_system_representation(representation)
        return self.kinematics.update(H_base, s).centroidal_momentum_matrix(representation)

    def centroidal_dynamics(self, H_base, s, contact_frames: Sequence[str], wrenches,
                            representation: str = "mixed") -> np.ndarray:
        """ᴳ̄ḣ (Eq. 1.2.36); :meth:`Kinematics.centroidal_dynamics`."""
        floating_base.check_system_representation(representation)
        floating_base.check_wrenches(contact_frames, wrenches)
        return self.kinematics.update(H_base, s).centroidal_dynamics(contact_frames, wrenches, representation)

    def mass_matrix(self, H_base, s, representation: str = "mixed") -> np.ndarray:
        """M(q) of Eq. (1.2.25); :meth:`Kinematics.mass_matrix`."""
        floating_base.check_system_representation(representation)
        return self.kinematics.update(H_base, s).mass_matrix(representation)

    def bias_forces(self, H_base, s, nu, representation: str = "mixed") -> np.ndarray:
        """C(q, ν)ν + G(q) of Eq. (1.2.25) for ν in ``representation``; :meth:`Kinematics.bias_forces`."""
        representation = floating_base.check_system_representation(representation)
        return self.kinematics.update(H_base, s, nu, representation).bias_forces(representation)
