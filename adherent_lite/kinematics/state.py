"""The stateful fast path :class:`Kinematics` (update once, query many) and the conversions of
q = (ᴵH_B, s) and of the mixed ν (Eq. 1.2.16) to pinocchio's free-flyer configuration and velocity.

Taught in ``book/02_multibody.ipynb``; overview in :mod:`adherent_lite.kinematics` and
``docs/architecture.md`` §8.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from adherent_lite import checks, floating_base, multibody, rigid

_FAST_ROTATION_TOL2 = (rigid.ROTATION_TOL / 4) ** 2
_LAST_ROW = [0.0, 0.0, 0.0, 1.0]
_BASE_ANGULAR = np.hstack([np.zeros((3, 3)), np.eye(3)])  # ∂ᴵω_F/∂[ᴵṗ_B; ᴵω_B] in the mixed representation


def pinocchio_configuration(H_base, s) -> np.ndarray:
    """pinocchio's free-flyer configuration ``[p, quaternion (x, y, z, w), s]`` from q = (ᴵH_B, s) (Eq. 1.2.13).

    >>> pinocchio_configuration(np.eye(4), np.zeros(2))
    array([0., 0., 0., 0., 0., 0., 1., 0., 0.])
    """
    import pinocchio as pin

    H_base = rigid.as_transform(H_base, "H_base")
    s = checks.as_array(s, np.shape(s), "s")
    if s.ndim != 1:
        raise ValueError(f"s must be a 1-D joint vector; got shape {s.shape}")
    return np.concatenate([H_base[:3, 3], pin.Quaternion(H_base[:3, :3]).coeffs(), s])


def pinocchio_velocity(H_base, nu) -> np.ndarray:
    """pinocchio's free-flyer velocity ᴮν = T ν (Eq. 1.2.15) from the mixed ν of Eq. (1.2.16).

    T = blockdiag(ᴵR_Bᵀ, ᴵR_Bᵀ, I_n) = blockdiag(``rigid.velocity_representation_transform(H_base,
    "mixed", "left")``, I_n): the base linear and angular velocities are rotated into the base axes.

    >>> pinocchio_velocity(np.diag([-1.0, -1.0, 1.0, 1.0]), [1.0, 0, 0, 0, 0, 1, 0.5])
    array([-1. ,  0. ,  0. ,  0. ,  0. ,  1. ,  0.5])
    """
    H_base = rigid.as_transform(H_base, "H_base")
    nu = checks.as_array(nu, np.shape(nu), "nu")
    if nu.ndim != 1 or nu.size < 6:
        raise ValueError(f"nu must be a 1-D system velocity of size 6 + n; got shape {nu.shape}")
    return np.concatenate([floating_base.base_velocity_map(H_base) @ nu[:6], nu[6:]])


class _FrameList(NamedTuple):
    joints: list          # pinocchio joint id of each frame
    placements: np.ndarray  # (k, 4, 4) frame placements in their joints
    supports: np.ndarray    # (k, 1, 6 + n) 1 on the columns that move each frame


class Kinematics:
    """Stateful kinematics of a free-floating robot on pinocchio: :meth:`update` once, then query.

    :meth:`update` validates (ᴵH_B, s, ν) and runs ``pin.computeJointJacobians`` (forward
    kinematics of every joint and all joint Jacobians in one pass). Queries read from that pass;
    the centroidal momentum matrix (``pin.computeCentroidalMap``) and the mass matrix
    (``pin.crba``) are computed on first request and cached until the next update. Frame ids are
    looked up once. Holds its own ``pinocchio.Data``: not thread-safe; returned arrays are fresh.

    Attributes after an update: ``H_base``, ``s``, ``nu`` (mixed, or None). ``joint_names``,
    ``frame_names`` (every frame attached to a link, as :class:`~adherent_lite.multibody.KinematicTree`),
    ``n_joints``, ``mass``, ``gravity``.
    """

    def __init__(self, model, joint_names: Sequence[str] | None = None):
        import pinocchio as pin

        tree = multibody.KinematicTree.from_model(model, joint_names)  # same checks, names and frame list
        self._pin = pin
        self.model = model
        self.data, self._dynamics_data, self._drift_data = model.createData(), model.createData(), model.createData()
        self.joint_names, self.frame_names = tree.joint_names, tree.frame_names
        self.n_joints, self.mass, self.gravity = tree.n_joints, tree.mass, tree.gravity
        self._frame_index = {n: i for i, n in enumerate(self.frame_names)}
        self._frame_ids = [model.getFrameId(n) for n in self.frame_names]
        self._frame_joints = tree.frame_links + 1  # pinocchio joint ids
        self._frame_placements = tree.frame_placements
        self._oMi = [self.data.oMi[j] for j in range(model.njoints)]  # updated in place by pinocchio
        self._frame_lists: dict[tuple[str, ...], _FrameList] = {}  # name lists resolved once
        # columns of each joint's Jacobian that move it: its support in the tree (Eq. 1.2.23)
        self._supports = np.zeros((model.njoints, 6 + self.n_joints))
        for j in range(1, model.njoints):
            for k in model.supports[j]:
                if k >= 1:
                    start = model.joints[k].idx_v
                    self._supports[j, start:start + model.joints[k].nv] = 1.0
        self._q = np.zeros(model.nq)
        self.H_base = self.s = self.nu = None
        self._invalidate()

    @classmethod
    def from_robot(cls, robot) -> Kinematics:
        """Fast path for a robot object exposing ``robot.model`` and ``robot.joint_names``."""
        return cls(robot.model, robot.joint_names)

    @classmethod
    def from_model(cls, model, joint_names: Sequence[str] | None = None) -> Kinematics:
        return cls(model, joint_names)

    # ---- the update ------------------------------------------------------------------------
    def update(self, H_base, s, nu=None, representation: str = "mixed") -> Kinematics:
        """Set q = (ᴵH_B, s) (Eq. 1.2.13) and optionally ν in ``representation``; returns ``self``.

        Raises ValueError naming ``H_base``, ``s`` or ``nu`` for a wrong shape, NaN/inf, or an
        ``H_base`` that is not a rigid transform. The check is a fast test; on failure the full
        validators of :mod:`adherent_lite.rigid` / :mod:`adherent_lite.checks` produce the message.
        """
        H_base, quaternion = self._pose(H_base)
        s = self._vector(s, (self.n_joints,), "s")
        if nu is not None:
            representation = floating_base.check_system_representation(representation)
            nu = self._vector(nu, (6 + self.n_joints,), "nu")
            if representation == "left":  # ν = T⁻¹ ᴮν, T⁻¹ = blockdiag(R, R, I)
                nu = np.concatenate([floating_base.base_velocity_map(H_base).T @ nu[:6], nu[6:]])
        q = self._q
        q[:3] = H_base[:3, 3]
        q[3:7] = quaternion
        q[7:] = s
        self._pin.computeJointJacobians(self.model, self.data, q)  # also forward kinematics (oMi)
        self.H_base, self.s, self.nu = H_base, s, nu
        self._T = floating_base.base_velocity_map(H_base)  # ᴮν_base = T ν_base
        self._invalidate()
        return self

    def update_joints(self, s) -> Kinematics:
        """Move the joints to ``s`` and keep the base pose of the last :meth:`update`; returns ``self``.

        For loops that hold the base still, such as the retargeting IK (base orientation given):
        only ``s`` is validated. ν is cleared (call :meth:`update` to set it).
        """
        self._require()
        s = self._vector(s, (self.n_joints,), "s")
        self._q[7:] = s
        self._pin.computeJointJacobians(self.model, self.data, self._q)
        self.s, self.nu = s, None
        self._invalidate()
        return self

    def _pose(self, H) -> tuple[np.ndarray, np.ndarray]:
        """(a private copy of H, its rotation as a pinocchio quaternion (x, y, z, w)).

        Fast test: H finite, last row exactly [0, 0, 0, 1] and ‖R − R(quaternion(R))‖_F below a
        quarter of ``rigid.ROTATION_TOL`` (then RᵀR = I within ``ROTATION_TOL`` and det R = +1, the
        test of ``rigid.as_rotation``). Anything else goes through ``rigid.as_transform``, which
        raises the precise error (or accepts H after all).
        """
        H = H.astype(float) if isinstance(H, np.ndarray) else rigid.as_transform(H, "H_base")  # own copy
        if H.shape == (4, 4):
            R = H[:3, :3]
            Q = self._pin.Quaternion(R)
            x, d = H.ravel(), (Q.matrix() - R).ravel()
            if math.isfinite(x @ x) and d @ d <= _FAST_ROTATION_TOL2 and H[3].tolist() == _LAST_ROW:
                return H, Q.coeffs()
        H = rigid.as_transform(H, "H_base")  # rotation within ROTATION_TOL: use the nearest unit quaternion
        Q = self._pin.Quaternion(H[:3, :3])
        Q.normalize()
        return H, Q.coeffs()

    @staticmethod
    def _vector(x, shape, name: str) -> np.ndarray:
        x = x.astype(float) if isinstance(x, np.ndarray) else checks.as_array(x, shape, name)  # own copy
        if x.shape == shape and np.isfinite(x).all():
            return x
        return checks.as_array(x, shape, name)  # raises the precise error

    def _invalidate(self) -> None:
        """Forget what was computed at the previous configuration (set lazily by the queries)."""
        self._cmm = self._mass_matrix = self._joint_poses = None
        self._drift_ready = False

    def _mixed(self, J: np.ndarray) -> np.ndarray:
        """J T in place for a fresh J acting on ᴮν (``floating_base.base_to_representation``, cached T)."""
        J[..., :6] = J[..., :6] @ self._T
        return J

    def _require(self, velocity: bool = False) -> None:
        if self.H_base is None:
            raise RuntimeError("call update(H_base, s) before querying the kinematics")
        if velocity and self.nu is None:
            raise RuntimeError("this quantity needs the system velocity: call update(H_base, s, nu)")

    def frame_index(self, frame: str) -> int:
        """Index of ``frame`` in ``frame_names`` (ValueError with close matches for an unknown name)."""
        return floating_base.lookup(frame, self._frame_index, "frame")

    # ---- frames ----------------------------------------------------------------------------
    def frame_pose(self, frame: str) -> np.ndarray:
        """ᴵH_F (Eq. 1.2.18): the parent joint's pose from the update times the constant placement.
        Peer: ``pin.updateFramePlacement(model, data, fid).homogeneous``."""
        f = self.frame_index(frame)
        self._require()
        return self._oMi[self._frame_joints[f]].homogeneous @ self._frame_placements[f]

    def frame_poses(self, frames: Sequence[str] | None = None) -> np.ndarray:
        """(k, 4, 4) poses of ``frames`` (default: all of ``frame_names``, in that order)."""
        if frames is not None:
            entry = self._frame_list(frames)
            self._require()
            return np.array([self._oMi[j].homogeneous for j in entry.joints]).reshape(-1, 4, 4) @ entry.placements
        self._require()
        if self._joint_poses is None:
            self._joint_poses = np.array([M.homogeneous for M in self._oMi])
        return self._joint_poses[self._frame_joints] @ self._frame_placements

    def _frame_list(self, frames) -> _FrameList:
        """The joints, placements and supports of a list of frame names, resolved once per list."""
        if isinstance(frames, str):
            raise TypeError("frames must be a sequence of frame names (e.g. ['l_sole', 'r_sole']), not a string")
        key = tuple(frames)
        entry = self._frame_lists.get(key)
        if entry is None:
            idx = np.array([self.frame_index(f) for f in key], dtype=int)
            joints = self._frame_joints[idx]
            entry = self._frame_lists[key] = _FrameList(joints.tolist(), self._frame_placements[idx],
                                                        self._supports[joints, None, :])
        return entry

    def jacobian(self, frame: str, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) Jacobian of a frame, as :meth:`KinematicTree.jacobian` (Eqs. 1.2.22-1.2.24).

        "mixed": ^{F[I]}J^{B[I]} maps ν to [ᴵȯ_F; ᴵω_{I,F}]; "left": ᶠJ maps ᴮν to ᶠv_{I,F}.
        Peer: ``pin.getFrameJacobian`` with ``LOCAL_WORLD_ALIGNED`` (times T) or ``LOCAL``.
        """
        representation = floating_base.check_system_representation(representation)
        f = self.frame_index(frame)
        self._require()
        fid = self._frame_ids[f]
        if representation == "left":
            return self._pin.getFrameJacobian(self.model, self.data, fid, self._pin.LOCAL)
        return self._mixed(self._pin.getFrameJacobian(self.model, self.data, fid, self._pin.LOCAL_WORLD_ALIGNED))

    def angular_jacobians(self, frames: Sequence[str]) -> np.ndarray:
        """(k, 3, 6 + n) angular rows of the mixed Jacobians of ``frames``, ᴵω_{I,F} = J_ω ν (Eq. 1.2.24).

        For orientation tasks (the retargeting IK, the torso task of the walking QP): the joint
        columns are the world joint axes on the frame's path (Eq. 1.2.23), zero elsewhere, read for
        all frames at once from the world joint Jacobian ``data.J`` of the update; the base columns
        are [0 I] (ᴵω_B enters every frame's angular velocity). Equals ``jacobian(frame)[3:]`` (tested).
        """
        entry = self._frame_list(frames)
        self._require()
        J = self.data.J[3:] * entry.supports
        J[:, :, :6] = _BASE_ANGULAR
        return J

    def frame_velocity(self, frame: str) -> np.ndarray:
        """Mixed velocity [ᴵȯ_F; ᴵω_{I,F}] = J_F ν of a frame (Eq. 1.2.24); needs ν in the update."""
        J = self.jacobian(frame)
        self._require(velocity=True)
        return J @ self.nu

    # ---- centre of mass and centroidal momentum --------------------------------------------
    def centroidal_momentum_matrix(self, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) J_CMM with ᴳ̄h = J_CMM ν (Eq. 1.2.34; erratum 1.2.34c: 6×(6+n)), cached.
        Peer: ``pin.computeCentroidalMap`` (which acts on ᴮν)."""
        representation = floating_base.check_system_representation(representation)
        self._require()
        if self._cmm is None:
            A = np.array(self._pin.computeCentroidalMap(self.model, self.data, self._q))
            self._cmm = (A, self._mixed(A.copy()))
        return self._cmm[0 if representation == "left" else 1].copy()

    def centroidal_momentum(self) -> np.ndarray:
        """ᴳ̄h = J_CMM ν = [linear; angular] momentum about the CoM, world axes (Eq. 1.2.34).
        Peer: ``pin.computeCentroidalMomentum``."""
        self._require(velocity=True)
        return self.centroidal_momentum_matrix() @ self.nu

    def com(self) -> np.ndarray:
        """x_CoM (Eq. 1.2.33) in the inertial frame. Peer: ``pin.centerOfMass``."""
        self._require()
        if self._cmm is None:
            self.centroidal_momentum_matrix()
        return np.array(self.data.com[0])  # computeCentroidalMap leaves it there

    def com_jacobian(self) -> np.ndarray:
        """(3, 6 + n) J_CoM with ẋ_CoM = J_CoM ν: the linear rows of J_CMM over m (ᴳ̄h_lin = m ẋ_CoM).
        Peer: ``pin.jacobianCenterOfMass`` (acting on ᴮν)."""
        return self.centroidal_momentum_matrix()[:3] / self.mass

    def com_velocity(self) -> np.ndarray:
        """ẋ_CoM = J_CoM ν. Peer: ``pin.centerOfMass(model, data, q, v)`` then ``data.vcom[0]``."""
        self._require(velocity=True)
        return self.com_jacobian() @ self.nu

    def centroidal_dynamics(self, contact_frames: Sequence[str], wrenches, representation: str = "mixed") -> np.ndarray:
        """ᴳ̄ḣ = Σ_k ᴳ̄X^{C_k} f_k + m ḡ (Eq. 1.2.36), as :meth:`KinematicTree.centroidal_dynamics`."""
        representation = floating_base.check_system_representation(representation)
        contact_frames, wrenches = floating_base.check_wrenches(contact_frames, wrenches)
        H_contacts = self.frame_poses(contact_frames)
        return floating_base.centroidal_rate(H_contacts, self.com(), wrenches, self.mass, self.gravity, representation)

    # ---- dynamics (Eq. 1.2.25) -------------------------------------------------------------
    def mass_matrix(self, representation: str = "mixed") -> np.ndarray:
        """(6 + n, 6 + n) M(q) of Eq. (1.2.25) for the system velocity of ``representation``, cached.

        "left" is ``pin.crba``; "mixed" is Tᵀ M_left T (the kinetic energy ½ νᵀ M ν is the same).
        In both M[:3, :3] = m I₃; in mixed M[:3, 3:6] = −m (x_CoM − ᴵp_B)^∧ (world axes).
        """
        representation = floating_base.check_system_representation(representation)
        self._require()
        if self._mass_matrix is None:
            M = np.array(self._pin.crba(self.model, self._dynamics_data, self._q))
            M = np.triu(M) + np.triu(M, 1).T
            M_T = self._mixed(M.copy())  # M T; M is symmetric, so (M T)ᵀ T = Tᵀ M T
            self._mass_matrix = (M, self._mixed(M_T.T.copy()))
        return self._mass_matrix[0 if representation == "left" else 1].copy()

    def bias_forces(self, representation: str = "mixed") -> np.ndarray:
        """(6 + n,) C(q, ν)ν + G(q) of Eq. (1.2.25) for the ν of the update, in ``representation``.

        "left": ``pin.nonLinearEffects``. "mixed": with ᴮν = T ν, M ν̇ + h = Tᵀ(M_l (T ν̇ + Ṫ ν) + h_l), so
        h = Tᵀ ``pin.rnea``(q, ᴮν, Ṫ ν) where Ṫ ν = [−ᴵR_Bᵀ(ᴵω_B × ᴵṗ_B); 0; 0].
        """
        representation = floating_base.check_system_representation(representation)
        self._require(velocity=True)
        v, T_dot_nu = self._left_velocity()
        if representation == "left":
            return np.array(self._pin.nonLinearEffects(self.model, self._dynamics_data, self._q, v))
        h = np.array(self._pin.rnea(self.model, self._dynamics_data, self._q, v, T_dot_nu))
        return np.concatenate([self._T.T @ h[:6], h[6:]])  # Tᵀ h

    def _left_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(ᴮν = T ν, Ṫ ν = [−ᴵR_Bᵀ(ᴵω_B × ᴵṗ_B); 0; 0]): pinocchio's velocity and, for ν̇ = 0, its rate."""
        nu = self.nu
        T_dot_nu = np.zeros(6 + self.n_joints)
        T_dot_nu[:3] = -self.H_base[:3, :3].T @ np.cross(nu[3:6], nu[:3])
        return np.concatenate([self._T @ nu[:6], nu[6:]]), T_dot_nu

    # ---- drift terms J̇ν (acceleration-level tasks) ----------------------------------------
    def _drift(self):
        """The pinocchio pass with ν̇ = 0 (``pin.centerOfMass(q, v, a)`` also runs forward kinematics
        with velocities and accelerations), cached until the next update."""
        self._require(velocity=True)
        if not self._drift_ready:
            v, a = self._left_velocity()
            self._pin.centerOfMass(self.model, self._drift_data, self._q, v, a)
            self._drift_ready = True
        return self._drift_data

    def jacobian_dot_nu(self, frame: str) -> np.ndarray:
        """J̇ν (6,) of a frame's mixed Jacobian: [ᴵp̈_F; ᴵω̇_F] when ν̇ = 0 (Eq. 1.2.24 differentiated), the
        drift of an acceleration-level task ᴵa_F = J ν̇ + J̇ν. Needs ν in the update.
        Peer: ``pin.getFrameClassicalAcceleration(..., LOCAL_WORLD_ALIGNED)`` with v̇ = Ṫν."""
        fid = self._frame_ids[self.frame_index(frame)]
        data = self._drift()
        return np.array(self._pin.getFrameClassicalAcceleration(self.model, data, fid, self._pin.LOCAL_WORLD_ALIGNED).vector)

    def com_jacobian_dot_nu(self) -> np.ndarray:
        """J̇_CoM ν (3,): the CoM acceleration when ν̇ = 0. Needs ν. Peer: ``data.acom[0]`` of
        ``pin.centerOfMass(model, data, q, v, a)``."""
        return np.array(self._drift().acom[0])
