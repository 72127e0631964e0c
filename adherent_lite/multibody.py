"""Floating-base multi-body kinematics and centroidal quantities from scratch (thesis §1.2).

Taught in ``book/02_multibody.ipynb``.

:class:`KinematicTree` rebuilds the kinematic tree of a free-floating robot from the topology stored
in a pinocchio model (parents, joint placements, joint axes, link inertias, frames) and then computes
everything with numpy and :mod:`adherent_lite.rigid` only:

* topology: link numbering ρ_l, the parent function λ_B and the paths π_B (§1.2, Figs. 1.2-1.3);
* forward kinematics ᴵH_L(q) (Eq. 1.2.18) from tree and joint transforms (Eqs. 1.2.3-1.2.5);
* Jacobians in the left-trivialized (Eqs. 1.2.22-1.2.23) and mixed (Eq. 1.2.24) representations;
* centre of mass (Eq. 1.2.33), centroidal momentum matrix (Eq. 1.2.34, with 6D inertias Eq. 1.2.30)
  and the right-hand side of the centroidal dynamics (Eq. 1.2.36).

The fast path with the same conventions, on pinocchio, is :mod:`adherent_lite.kinematics`; the
tree is its independent oracle (and the other way round). The conventions both share live in
:mod:`adherent_lite.floating_base` (re-exported here): :func:`integrate_configuration` steps q with
a constant system velocity and :func:`numerical_jacobian` is the finite-difference oracle of any
forward-kinematics function.

Conventions (``docs/architecture.md``): ``H_base`` is ᴵH_B (4×4), ``s`` the joint positions in ``joint_names``
order (pinocchio's depth-first order). System velocities of size 6 + n are either

``"mixed"``  ν = [ᴵȯ_B; ᴵω_{I,B}; ṡ]           (Eq. 1.2.16, the default), or
``"left"``   ᴮν = [ᴮv_{I,B}; ᴮω_{I,B}; ṡ]       (Eq. 1.2.15, pinocchio's free-flyer velocity).

A frame Jacobian in representation ``r`` maps the system velocity in ``r`` to the frame velocity in
``r``: [ᴵȯ_F; ᴵω_{I,F}] for "mixed", the body velocity ᶠv_{I,F} for "left".

>>> import numpy as np
>>> from adherent_lite.robots import icub
>>> tree = KinematicTree.from_robot(icub())
>>> tree.n_joints, tree.n_links, tree.parent("l_hip_1"), tree.path("l_hip_2")
(32, 33, 'root_link', ('l_hip_1', 'l_hip_2'))
>>> tree.jacobian(np.eye(4), np.zeros(32), "l_sole", representation="mixed").shape
(6, 38)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from adherent_lite import checks, rigid

from adherent_lite.floating_base import (SYSTEM_REPRESENTATIONS, base_to_representation, base_velocity_map,  # noqa: F401
                                        centroidal_rate, check_configuration, check_system_representation,
                                        check_wrenches, integrate_configuration, lookup, numerical_jacobian)

_AXIS_JOINTS = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


# --------------------------------------------------------------------------------------------
# the from-scratch kinematic tree
# --------------------------------------------------------------------------------------------


class KinematicTree:
    """Kinematic tree of a free-floating robot with revolute joints (thesis §1.2), on numpy.

    Build it with :meth:`from_robot` or :meth:`from_model`. Links are numbered as in pinocchio,
    which is a valid link numbering ρ_l (every link has a higher number than its parent; the base
    ``link_names[0]`` has number 0); joint ``joint_names[k]`` has child link ``link_names[k + 1]``,
    i.e. joints are numbered as their child link (Fig. 1.3). Each link frame coincides with the
    successor frame of its parent joint, so the parent-to-child transform is the constant tree
    transform followed by the joint rotation (Eq. 1.2.3).

    Attributes: ``link_names``, ``joint_names``, ``frame_names`` (every frame attached to a link,
    e.g. ``"l_sole"``), ``parent_indices`` (λ_B as link numbers, −1 for the base),
    ``joint_axes`` (n, 3) in the successor frames, ``tree_transforms`` (n_links, 4, 4) with
    ``tree_transforms[i]`` = ^{λ(L_i)}H_{p(J_i)}, ``spatial_inertias`` (n_links, 6, 6) of Eq. (1.2.30),
    ``link_masses``, ``link_coms``, ``mass`` and ``gravity`` (3,).
    """

    def __init__(self, *, link_names, parent_indices, joint_names, joint_axes, tree_transforms,
                 link_masses, link_coms, link_rotational_inertias, frame_names, frame_links,
                 frame_placements, gravity):
        self.link_names: tuple[str, ...] = tuple(link_names)
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self.parent_indices = np.asarray(parent_indices, dtype=int)
        self.n_links = len(self.link_names)
        self.n_joints = len(self.joint_names)
        if self.n_links != self.n_joints + 1:
            raise ValueError(f"a kinematic tree has n_l = n_j + 1 links; got {self.n_links} links, {self.n_joints} joints")
        if self.parent_indices[0] != -1 or np.any(self.parent_indices[1:] >= np.arange(1, self.n_links)):
            raise ValueError("parent_indices must be -1 for the base and smaller than the child's number otherwise")
        self.joint_axes = np.asarray(joint_axes, dtype=float)
        self.tree_transforms = np.asarray(tree_transforms, dtype=float)
        self.link_masses = np.asarray(link_masses, dtype=float)
        self.link_coms = np.asarray(link_coms, dtype=float)
        self.frame_names: tuple[str, ...] = tuple(frame_names)
        self.frame_links = np.asarray(frame_links, dtype=int)
        self.frame_placements = np.asarray(frame_placements, dtype=float)
        self.gravity = np.asarray(gravity, dtype=float)
        self.mass = float(self.link_masses.sum())
        # 6D inertia of each link in its own frame, Eq. (1.2.30). The rotational block is the 3D
        # inertia about the link-frame origin o_L (parallel-axis theorem from the one about the CoM).
        mc_hat = np.array([rigid.hat(m * c) for m, c in zip(self.link_masses, self.link_coms)])
        c_hat = np.array([rigid.hat(c) for c in self.link_coms])
        inertia_origin = (np.asarray(link_rotational_inertias, dtype=float)
                          - np.einsum("k,kij,kjl->kil", self.link_masses, c_hat, c_hat))
        self.spatial_inertias = np.zeros((self.n_links, 6, 6))
        self.spatial_inertias[:, :3, :3] = self.link_masses[:, None, None] * np.eye(3)
        self.spatial_inertias[:, :3, 3:] = -mc_hat
        self.spatial_inertias[:, 3:, :3] = mc_hat
        self.spatial_inertias[:, 3:, 3:] = inertia_origin
        self._link_index = {n: i for i, n in enumerate(self.link_names)}
        self._frame_index = {n: i for i, n in enumerate(self.frame_names)}
        # joint motion subspace vectors S = [0; a] (Eq. 1.2.11), constant for revolute joints
        self._motion_subspaces = np.concatenate([np.zeros((self.n_joints, 3)), self.joint_axes], axis=1)

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def from_robot(cls, robot) -> KinematicTree:
        """Tree of a robot object exposing ``robot.model`` (pinocchio, free-flyer root) and
        ``robot.joint_names`` (e.g. :func:`adherent_lite.robots.icub`)."""
        return cls.from_model(robot.model, robot.joint_names)

    @classmethod
    def from_model(cls, model, joint_names: Sequence[str] | None = None) -> KinematicTree:
        """Read the topology, axes, placements and inertias of a pinocchio model.

        The root joint must be a free flyer (the floating base, §1.2) and every other joint a
        1-DoF revolute joint (RX/RY/RZ or RevoluteUnaligned), the thesis assumption of §1.2.
        ``joint_names``, if given, must equal the model's joint order.
        """
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ValueError("model must have a free-flyer root joint (build it with pinocchio.JointModelFreeFlyer())")
        model_joints = tuple(model.names[j] for j in range(2, model.njoints))
        if joint_names is not None and tuple(joint_names) != model_joints:
            raise ValueError("joint_names must list the model's joints in pinocchio order")
        axes = []
        for j in range(2, model.njoints):
            joint = model.joints[j]
            kind = joint.shortname()
            if kind in _AXIS_JOINTS:
                axes.append(_AXIS_JOINTS[kind])
            elif kind == "JointModelRevoluteUnaligned":
                axis = np.array(joint.extract().axis, dtype=float)
                axes.append(axis / np.linalg.norm(axis))
            else:
                raise ValueError(f"joint {model.names[j]!r} is a {kind}; only 1-DoF revolute joints are supported (§1.2)")
        # the link of joint j is the body frame that pinocchio created right after joint j's frame
        joint_frame = {f.parentJoint: i for i, f in enumerate(model.frames) if str(f.type) == "JOINT"}
        link_of = {f.parentJoint: f.name for i, f in enumerate(model.frames)
                   if str(f.type) == "BODY" and f.parentFrame == joint_frame.get(f.parentJoint)}
        frames = [f for f in model.frames if f.parentJoint >= 1]
        inertias = [model.inertias[j] for j in range(1, model.njoints)]
        return cls(
            link_names=[link_of.get(j, model.names[j]) for j in range(1, model.njoints)],
            parent_indices=[-1] + [model.parents[j] - 1 for j in range(2, model.njoints)],
            joint_names=model_joints,
            joint_axes=axes,
            tree_transforms=[np.eye(4)] + [model.jointPlacements[j].homogeneous for j in range(2, model.njoints)],
            link_masses=[I.mass for I in inertias],
            link_coms=[np.array(I.lever) for I in inertias],
            link_rotational_inertias=[np.array(I.inertia) for I in inertias],
            frame_names=[f.name for f in frames],
            frame_links=[f.parentJoint - 1 for f in frames],
            frame_placements=[f.placement.homogeneous for f in frames],
            gravity=np.array(model.gravity.linear),
        )

    # ---- topology (§1.2, Figs. 1.2-1.3) ------------------------------------------------------
    def link_number(self, link: str) -> int:
        """ρ_l(link): the base is 0, every other link has a higher number than its parent."""
        return lookup(link, self._link_index, "link")

    def parent(self, link: str) -> str | None:
        """λ_B(link), the parent link; None for the base (λ_B is defined on L \\ {B})."""
        p = self.parent_indices[self.link_number(link)]
        return None if p < 0 else self.link_names[p]

    def parent_joint(self, link: str) -> str | None:
        """The joint J_i whose child is ``link`` (same number as the link); None for the base."""
        i = self.link_number(link)
        return None if i == 0 else self.joint_names[i - 1]

    def children(self, link: str) -> tuple[str, ...]:
        """Links whose parent is ``link``."""
        i = self.link_number(link)
        return tuple(self.link_names[k] for k in np.flatnonzero(self.parent_indices == i))

    def path(self, link: str) -> tuple[str, ...]:
        """π_B(link): links from the base (excluded) to ``link`` (included), in order."""
        return tuple(self.link_names[i] for i in self._path_indices(self.link_number(link)))

    def _path_indices(self, i: int) -> list[int]:
        path = []
        while i > 0:
            path.append(i)
            i = self.parent_indices[i]
        return path[::-1]

    def frame_link(self, frame: str) -> str:
        """The link a frame is rigidly attached to (``"l_sole"`` → ``"l_ankle_2"`` on iCub)."""
        return self.link_names[self.frame_links[lookup(frame, self._frame_index, "frame")]]

    def tree_layout(self) -> np.ndarray:
        """(n_links, 2) positions for drawing the tree as a graph (Fig. 1.3): leaves at consecutive
        x in depth-first order, each parent centred over its children, y = −depth."""
        xy = np.zeros((self.n_links, 2))
        depth = np.zeros(self.n_links)
        for i in range(1, self.n_links):
            depth[i] = depth[self.parent_indices[i]] + 1
        xy[:, 1] = -depth
        is_leaf = ~np.isin(np.arange(self.n_links), self.parent_indices)
        xy[is_leaf, 0] = np.arange(is_leaf.sum())  # pinocchio's numbering is depth-first
        for i in range(self.n_links - 1, -1, -1):  # children before parents
            kids = np.flatnonzero(self.parent_indices == i)
            if kids.size:
                xy[i, 0] = xy[kids, 0].mean()
        return xy

    # ---- kinematics --------------------------------------------------------------------------
    def _frame(self, frame: str) -> int:
        return lookup(frame, self._frame_index, "frame")

    def parent_to_child_transforms(self, s) -> np.ndarray:
        """(n_links, 4, 4): ^{λ(L_i)}H_{L_i}(s_i) = tree transform · joint transform (Eqs. 1.2.3-1.2.5).

        Entry 0 (the base, which has no parent joint) is the identity. The joint rotation uses the
        corrected Rodrigues formula (:func:`adherent_lite.rigid.rodrigues`, Eq. 1.2.5 erratum).
        """
        s = checks.as_array(s, (self.n_joints,), "s")
        joint = np.tile(np.eye(4), (self.n_links, 1, 1))
        for k in range(self.n_joints):
            joint[k + 1, :3, :3] = rigid.rodrigues(self.joint_axes[k], s[k])
        return self.tree_transforms @ joint

    def _link_poses(self, H_base: np.ndarray, local: np.ndarray) -> np.ndarray:
        H = np.empty((self.n_links, 4, 4))
        H[0] = H_base
        for i in range(1, self.n_links):
            H[i] = H[self.parent_indices[i]] @ local[i]
        return H

    def link_poses(self, H_base, s) -> np.ndarray:
        """(n_links, 4, 4) world poses ᴵH_{L_i}(q) of all links, ordered as ``link_names`` (Eq. 1.2.18)."""
        H_base, s = check_configuration(H_base, s, self.n_joints)
        return self._link_poses(H_base, self.parent_to_child_transforms(s))

    def forward_kinematics(self, H_base, s, frame: str) -> np.ndarray:
        """ᴵH_F(q) of a frame F on link L (Eq. 1.2.18, followed by the constant placement ᴸH_F).

        >>> import numpy as np
        >>> from adherent_lite.robots import icub
        >>> tree = KinematicTree.from_robot(icub())
        >>> bool(tree.forward_kinematics(np.eye(4), np.zeros(32), "l_sole")[2, 3] < -0.5)
        True
        """
        f = self._frame(frame)
        return self.link_poses(H_base, s)[self.frame_links[f]] @ self.frame_placements[f]

    def forward_kinematics_all(self, H_base, s) -> np.ndarray:
        """(n_frames, 4, 4) poses of every frame in ``frame_names`` order, from one pass over the tree."""
        return self.link_poses(H_base, s)[self.frame_links] @ self.frame_placements

    def _link_jacobians(self, local: np.ndarray, links) -> dict[int, np.ndarray]:
        """Left-trivialized Jacobians ᴸJ^B_{I,L} (Eq. 1.2.22) of ``links`` (closed under λ_B).

        Uses the recursion ᴸⁱJ = ᴸⁱX_{λ(L_i)} ^{λ(L_i)}J + S_i e_{6+i}ᵀ, i.e. Eq. (1.2.21) written
        link by link: unrolled along π_B(L_i) it gives the base block ᴸⁱX_B and the joint columns
        ᴸⁱX_{L_k} S_k of Eq. (1.2.23), zero for joints off the path.
        """
        J = {0: np.eye(6, 6 + self.n_joints)}
        for i in links:
            if i == 0:
                continue
            J_i = rigid.velocity_transform(rigid.inverse_transform(local[i])) @ J[self.parent_indices[i]]
            J_i[:, 5 + i] += self._motion_subspaces[i - 1]
            J[i] = J_i
        return J

    def jacobian(self, H_base, s, frame: str, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) Jacobian of a frame F (Eqs. 1.2.22-1.2.24).

        ``"left"``: ᶠJ^B_{I,F}, mapping ᴮν (Eq. 1.2.15) to the body velocity ᶠv_{I,F} (Eq. 1.2.22), with
        the frame's constant placement applied as ᶠX_L ᴸJ. ``"mixed"``: ^{F[I]}J^{B[I]}_{I,F} =
        ^{F[I]}X_F ᶠJ blockdiag(ᴮX_{B[I]}, I_n), mapping ν (Eq. 1.2.16) to [ᴵȯ_F; ᴵω_{I,F}] (Eq. 1.2.24).
        Peer: ``pin.computeFrameJacobian`` with ``LOCAL`` / ``LOCAL_WORLD_ALIGNED`` (whose base
        columns act on the left base twist; see :class:`adherent_lite.kinematics.Kinematics`).
        """
        representation = check_system_representation(representation)
        f = self._frame(frame)
        H_base, s = check_configuration(H_base, s, self.n_joints)
        local = self.parent_to_child_transforms(s)
        link = self.frame_links[f]
        J_link = self._link_jacobians(local, self._path_indices(link))[link]
        J = rigid.velocity_transform(rigid.inverse_transform(self.frame_placements[f])) @ J_link
        if representation == "left":
            return J
        H_F = self._link_poses(H_base, local)[link] @ self.frame_placements[f]
        return base_to_representation(rigid.velocity_representation_transform(H_F, "left", "mixed") @ J, H_base, "mixed")

    def _com(self, H_links: np.ndarray) -> np.ndarray:
        points = np.einsum("kij,kj->ki", H_links[:, :3, :3], self.link_coms) + H_links[:, :3, 3]
        return self.link_masses @ points / self.mass

    def com(self, H_base, s) -> np.ndarray:
        """x_CoM = ᴵH_B Σ_i (m_i/m) ᴮH_{L_i} ᴸⁱc_i (Eq. 1.2.33), in the inertial frame. Peer: ``pin.centerOfMass``."""
        return self._com(self.link_poses(H_base, s))

    def centroidal_momentum_matrix(self, H_base, s, representation: str = "mixed") -> np.ndarray:
        """(6, 6 + n) centroidal momentum matrix J_CMM with ᴳ̄h = J_CMM ν (Eq. 1.2.34).

        ᴳ̄h = ᴳ̄X^B Σ_i ᴮX^{L_i} 𝕄_{L_i} ᴸⁱJ_{I,L_i} ᴮν (Eqs. 1.2.30-1.2.34b); Ḡ has its origin at the
        CoM and the orientation of I, ᴳ̄h = [linear; angular] momentum. ``representation`` says
        which system velocity ν the matrix acts on ("mixed", the default, or "left"); ᴳ̄h is the
        same. Erratum Eq. (1.2.34c): J_CMM is 6×(6+n), not 6×n. Peer: ``pin.computeCentroidalMap``
        (which acts on the left velocity).
        """
        representation = check_system_representation(representation)
        H_base, s = check_configuration(H_base, s, self.n_joints)
        local = self.parent_to_child_transforms(s)
        H = self._link_poses(H_base, local)
        J = self._link_jacobians(local, range(self.n_links))
        H_B_inv = rigid.inverse_transform(H_base)
        h_B = sum(rigid.force_transform(H_B_inv @ H[i]) @ self.spatial_inertias[i] @ J[i] for i in range(self.n_links))
        H_G_B = H_base.copy()
        H_G_B[:3, 3] -= self._com(H)  # ᴳ̄H_B
        return base_to_representation(rigid.force_transform(H_G_B) @ h_B, H_base, representation)

    def centroidal_dynamics(self, H_base, s, contact_frames: Sequence[str], wrenches,
                            representation: str = "mixed") -> np.ndarray:
        """Rate of change of the centroidal momentum, ᴳ̄ḣ = Σ_k ᴳ̄X^{C_k} f_k + m ḡ (Eq. 1.2.36).

        ``wrenches`` is (n_c, 6), one [force; torque] per name in ``contact_frames``. With
        ``representation="mixed"`` (default, the convention of §1.2.2) f_k = _{C_k[I]}f_k: torque about
        the origin of C_k, both vectors in world axes (Eq. 1.1.41). With ``"left"``, f_k = _{C_k}f_k in
        the coordinates of C_k, exactly as printed in Eq. (1.2.36b). ḡ = [g; 0] uses the model's
        gravity vector g (``self.gravity``).
        """
        representation = check_system_representation(representation)
        contact_frames, wrenches = check_wrenches(contact_frames, wrenches)
        idx = [self._frame(c) for c in contact_frames]
        H = self.link_poses(H_base, s)
        H_contacts = H[self.frame_links[idx]] @ self.frame_placements[idx]
        return centroidal_rate(H_contacts, self._com(H), wrenches, self.mass, self.gravity, representation)

    def skeleton_segments(self, H_base, s, frames: Sequence[str] = ()) -> np.ndarray:
        """(n_links − 1 + len(frames), 2, 3) segments for a stick figure: for every link, its
        parent's origin and its own origin (world coordinates); then, for each name in ``frames``,
        the origin of the link it is attached to and the frame's origin (e.g. soles and hands)."""
        if isinstance(frames, str):
            raise TypeError("frames must be a sequence of frame names, not a string")
        idx = [self._frame(f) for f in frames]
        H = self.link_poses(H_base, s)
        o = H[:, :3, 3]
        segments = [np.stack([o[self.parent_indices[i]], o[i]]) for i in range(1, self.n_links)]
        segments += [np.stack([o[self.frame_links[f]], (H[self.frame_links[f]] @ self.frame_placements[f])[:3, 3]]) for f in idx]
        return np.array(segments).reshape(-1, 2, 3)
