"""Whole-Body Geometric Retargeting (thesis §5.1.1, Eq. 5.1.1, Fig. 5.1).

Taught in ``book/07_mocap_and_retargeting.ipynb``.

WBGR pairs m = 13 human segments with robot links (:data:`CORRESPONDENCES`, ``docs/architecture.md`` §7) and
accounts for how the frames of each pair differ by a constant rotation ᴴR_R^i, found by placing
human and robot in the same reference posture (the N-pose: standing, arms down, facing +x):

    ᴴR_R^i = (ᴵR_H^i,ref)ᵀ ᴵR_R^i,ref                       (calibration, :class:`Calibration`)
    ᴵR_R^i(t) = ᴵR_H^i(t) ᴴR_R^i                              (targets, Eq. 5.1.1)

The pelvis target is the robot base orientation; the other 12 targets are tracked by an inverse
kinematics over the 32 joints (:class:`OrientationIK`): Gauss–Newton steps, each a box-constrained
QP

    min_Δ  Σ_i w_i |J_i Δ − e_i|² + λ|Δ|²    s.t.  s_min − s ≤ Δ ≤ s_max − s,

where e_i = log(ᴵR_R^i,target ᴵR_i(s)ᵀ) is the world-frame orientation error of link i and J_i the
angular rows of its world-aligned (mixed, Eq. 1.2.20) Jacobian with respect to the joints; the
base orientation is fixed by the pelvis. Solutions are warm-started frame to frame. The QP is
solved by OSQP [Stellato et al., 2020], the solver the thesis cites, called directly with a fixed
sparsity pattern (``solver="osqp"``); ``"cvxpy"`` builds the same QP in cvxpy (OSQP underneath) and
``"bvls"`` solves it as the bounded least-squares problem it is (scipy ``lsq_linear``, an exact
active-set method) — both are there for the benchmark and as cross-checks in the tests.

Like the original ADHERENT pipeline, the foot targets keep only their yaw (robot soles parallel to
the ground) and the head target takes roll and pitch from the T8 target (``flat_feet``,
``straight_head``).

Kinematics go through the fast path :class:`adherent_lite.kinematics.Kinematics`: one
``update_joints`` per Gauss–Newton step, then the 12 link orientations (``frame_poses``) and the
angular rows of their Jacobians (``angular_jacobians``), both read from the same pinocchio pass. The
IK works in base axes, with the kinematics' base at the identity: targets ᴮR = ᴵR_Bᵀ ᴵR_target give
errors ᴵR_Bᵀ e_i and Jacobian rows ᴵR_Bᵀ J_i, so each 3-row block of the least-squares problem is
turned by the same rotation and the QP, hence its solution, is unchanged.
The orientation errors use pinocchio's ``log3``, the peer of :func:`adherent_lite.rigid.log_so3`
(which validates its input and is written to be read: 50× slower, too slow for this inner loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite import checks, rigid
from adherent_lite.kinematics import Kinematics
from adherent_lite.mocap.skeleton import WBGR_SEGMENTS, reference_orientations, require_segment_map

CORRESPONDENCES = {
    "Pelvis": "root_link", "T8": "chest", "Head": "head",
    "LeftUpperLeg": "l_upper_leg", "LeftLowerLeg": "l_lower_leg", "LeftFoot": "l_foot",
    "RightUpperLeg": "r_upper_leg", "RightLowerLeg": "r_lower_leg", "RightFoot": "r_foot",
    "LeftUpperArm": "l_upper_arm", "LeftForeArm": "l_forearm",
    "RightUpperArm": "r_upper_arm", "RightForeArm": "r_forearm",
}
"""Human segment → iCub link (thesis Fig. 5.1; numbered 1..13 in ``WBGR_SEGMENTS`` order)."""
TARGET_SEGMENTS = WBGR_SEGMENTS[1:]
TARGET_LINKS = tuple(CORRESPONDENCES[s] for s in TARGET_SEGMENTS)
ROBOT_REFERENCE_BASE_YAW = np.pi
"""iCub's base frame has its x axis pointing backward (the frontal axis is −x, ``docs/architecture.md`` §7): in the
reference posture the base is turned by π about z so that the robot faces +x like the human."""
SOLVERS = ("osqp", "cvxpy", "bvls")


def robot_reference_joints(robot) -> np.ndarray:
    """iCub's N-pose: all joints at zero (straight legs, arms hanging down; see book chapter 7)."""
    return robot.neutral_joints()


@dataclass(frozen=True)
class Calibration:
    """The constant rotations ᴴR_R^i of WBGR, one per correspondence, in ``WBGR_SEGMENTS`` order.

    Also keeps the human reference orientations ᴵR_H^i,ref, used to make the foot and head targets
    level in the human's own reference frames (``flat_feet``, ``straight_head``).
    """

    segments: tuple[str, ...]
    links: tuple[str, ...]
    rotations: np.ndarray        # (13, 3, 3) ᴴR_R
    human_reference: np.ndarray  # (13, 3, 3) ᴵR_H,ref

    @classmethod
    def from_reference(cls, human_reference: dict, robot, s_ref=None,
                       base_yaw: float = ROBOT_REFERENCE_BASE_YAW) -> Calibration:
        """ᴴR_R^i = (ᴵR_H^i,ref)ᵀ ᴵR_R^i,ref with the robot at ``s_ref`` (default: the N-pose, zeros)
        and its base turned by ``base_yaw`` (both facing +x). ``human_reference`` maps each of the 13
        WBGR segments to its world orientation in the same posture."""
        missing = [s for s in WBGR_SEGMENTS if s not in human_reference]
        if missing:
            raise ValueError(f"human_reference lacks the WBGR segments {missing}")
        s_ref = robot_reference_joints(robot) if s_ref is None else robot.check_joints(s_ref, "s_ref")
        H = rigid.transform(rigid.axis_rotation("z", checks.as_scalar(base_yaw, "base_yaw")), np.zeros(3))
        human = np.array([rigid.as_rotation(human_reference[s], f"human_reference[{s!r}]", tol=1e-5)
                          for s in WBGR_SEGMENTS])
        links = tuple(CORRESPONDENCES[s] for s in WBGR_SEGMENTS)
        robot_R = Kinematics.from_robot(robot).update(H, s_ref).frame_poses(links)[:, :3, :3]
        return cls(WBGR_SEGMENTS, links, np.swapaxes(human, 1, 2) @ robot_R, human)

    @classmethod
    def from_motion(cls, motion, robot, **kwargs) -> Calibration:
        """Calibration from the motion's skeleton: its N-pose (``skeleton.reference_orientations``)."""
        return cls.from_reference(reference_orientations(motion), robot, **kwargs)


def closest_yaw(R: np.ndarray) -> np.ndarray:
    """Angle of the rotation about z closest to R (Frobenius norm): argmax_ψ tr(R_z(ψ)ᵀ R).

    Unlike the Euler yaw atan2(R₁₀, R₀₀), it stays meaningful when the x axis points nearly
    vertically (a toe-pointing foot), because it also uses the y axis.

    >>> round(float(closest_yaw(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))), 6)
    1.570796
    """
    return np.arctan2(R[..., 1, 0] - R[..., 0, 1], R[..., 0, 0] + R[..., 1, 1])


def human_orientations(motion) -> np.ndarray:
    """(N, 13, 3, 3) world orientations ᴵR_H of the 13 WBGR segments of ``motion``."""
    mapping = require_segment_map(motion)
    idx = [motion.names.index(mapping[s]) for s in WBGR_SEGMENTS]
    R = motion.orientations[:, idx]
    if not np.all(np.isfinite(R)):
        bad = [s for s, j in zip(WBGR_SEGMENTS, idx) if not np.all(np.isfinite(motion.orientations[:, j]))]
        raise ValueError(f"motion has no orientation for the WBGR segments {bad}")
    return R


def link_targets(motion, calibration: Calibration, flat_feet: bool = True,
                 straight_head: bool = True) -> np.ndarray:
    """(N, 13, 3, 3) target link orientations ᴵR_R^i = ᴵR_H^i ᴴR_R^i (thesis Eq. 5.1.1).

    Index 0 (Pelvis → root_link) is the robot base orientation. ``flat_feet`` keeps only the yaw of
    each human foot relative to its reference orientation (soles parallel to the ground; the yaw of
    the closest rotation about the vertical, see :func:`closest_yaw`);
    ``straight_head`` gives the head the roll and pitch of T8 (relative to their references) and
    its own yaw, as the ADHERENT code does.
    """
    from scipy.spatial.transform import Rotation

    R_h = human_orientations(motion).copy()
    ref = calibration.human_reference
    rel = R_h @ np.swapaxes(ref, 1, 2)[None]  # human orientation relative to its N-pose
    seg = {s: i for i, s in enumerate(WBGR_SEGMENTS)}
    if flat_feet:
        for s in ("LeftFoot", "RightFoot"):
            i = seg[s]
            yaw = closest_yaw(rel[:, i])
            R_h[:, i] = Rotation.from_euler("z", yaw[:, None]).as_matrix() @ ref[i]
    if straight_head:
        i, j = seg["Head"], seg["T8"]
        roll_pitch = Rotation.from_matrix(rel[:, j]).as_euler("xyz")
        yaw = Rotation.from_matrix(rel[:, i]).as_euler("xyz")[:, 2]
        R_h[:, i] = Rotation.from_euler("xyz", np.column_stack([roll_pitch[:, :2], yaw])).as_matrix() @ ref[i]
    return R_h @ calibration.rotations[None]


class OrientationIK:
    """Orientation inverse kinematics of the 32 joints with the base orientation given (see module doc).

    ``weights`` maps link names to the weights w_i (default 1 for every link); ``damping`` is λ;
    each :meth:`solve` runs Gauss–Newton QP steps until max|Δ| < ``tolerance`` or ``max_iterations``.
    The default tolerance, 1e-4 rad, changes the joint angles by less than 1e-4 rad with respect to
    1e-5 (measured on the CMU clip) and saves a quarter of the iterations there (5.8 vs 7.6 per frame).
    ``solver`` is ``"osqp"``, ``"cvxpy"`` or ``"bvls"`` (module docstring).
    """

    def __init__(self, robot, links=TARGET_LINKS, weights: dict | None = None, damping: float = 1e-6,
                 max_iterations: int = 20, tolerance: float = 1e-4, solver: str = "osqp"):
        import pinocchio as pin

        self.robot, self.links, self.solver = robot, tuple(links), checks.as_choice(solver, "solver", SOLVERS)
        for link in self.links:
            robot.check_frame(link)
        weights = dict(weights or {})
        unknown = sorted(set(weights) - set(self.links))
        if unknown:
            raise ValueError(f"weights names links that are not targets: {unknown}; targets are {self.links}")
        w = np.array([checks.as_positive(weights.get(link, 1.0), f"weights[{link!r}]", allow_zero=True)
                      for link in self.links])
        damping = checks.as_positive(damping, "damping", allow_zero=True)
        tolerance = checks.as_positive(tolerance, "tolerance")
        max_iterations = checks.as_count(max_iterations, "max_iterations")
        self.weights, self.damping = w, damping
        self.qp_calls = 0
        self.max_iterations, self.tolerance = max_iterations, tolerance
        self._log3 = pin.log3
        self._kinematics = Kinematics.from_robot(robot)
        self._kinematics.update(np.eye(4), robot.neutral_joints())  # base at the identity (module doc)
        self._sqrt_w = np.sqrt(w)
        self.lower, self.upper = robot.lower_limits.copy(), robot.upper_limits.copy()
        self._backend = None

    # --- kinematics --------------------------------------------------------------------------------
    def link_rotations(self, R_base, s) -> np.ndarray:
        """(n_links, 3, 3) world orientations of the target links at (R_base, s)."""
        return np.asarray(R_base) @ self._kinematics.update_joints(s).frame_poses(self.links)[:, :3, :3]

    def errors(self, R_base, s, targets) -> np.ndarray:
        """(n_links, 3) world-frame orientation errors log(R_target R(s)ᵀ) = ᴵR_B log(ᴮR_target ᴮR_iᵀ)."""
        R_base = np.asarray(R_base)
        self._kinematics.update_joints(s)
        return self._errors(R_base.T @ np.asarray(targets)) @ R_base.T

    def _errors(self, targets_base) -> np.ndarray:
        """Base-axes errors log(ᴮR_target ᴮR_iᵀ) at the joints of the last ``update_joints``."""
        E = targets_base @ np.swapaxes(self._kinematics.frame_poses(self.links)[:, :3, :3], 1, 2)
        return np.array([self._log3(E_i) for E_i in E])

    def _linearize(self, targets_base) -> tuple[np.ndarray, np.ndarray]:
        """Weighted stacked A (3m, n) and b (3m,) with J_i Δ ≈ e_i at the joints of the last update, in
        base axes: J_i are the joint columns of the angular rows of link i's Jacobian (Eq. 1.2.24)."""
        e = self._errors(targets_base)
        J = self._kinematics.angular_jacobians(self.links)[:, :, 6:] * self._sqrt_w[:, None, None]
        return J.reshape(-1, J.shape[2]), (e * self._sqrt_w[:, None]).ravel()

    # --- the QP --------------------------------------------------------------------------------------
    def qp_step(self, A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """argmin |A Δ − b|² + λ|Δ|² subject to lo ≤ Δ ≤ hi, with the configured solver."""
        self.qp_calls += 1
        if self._backend is None:
            self._backend = {"osqp": _OSQPBackend, "cvxpy": _CvxpyBackend, "bvls": _BVLSBackend}[self.solver](
                A.shape, self.damping)
        return self._backend.solve(A, b, lo, hi)

    def solve(self, R_base, targets, s0) -> tuple[np.ndarray, np.ndarray, int]:
        """Joint positions tracking ``targets`` (n_links, 3, 3) from the warm start ``s0``.

        Returns (s, orientation error angles (n_links,) [rad], iterations). ``s`` is within limits.
        """
        n = len(self.links)
        targets = checks.as_array(targets, (n, 3, 3), "targets", what=f"finite with shape ({n}, 3, 3)")
        R_base = rigid.as_rotation(R_base, "R_base", tol=1e-5)
        targets_base = R_base.T @ targets
        s = np.clip(self.robot.check_joints(s0, "s0"), self.lower, self.upper)
        self._kinematics.update_joints(s)
        it = 0
        for it in range(1, self.max_iterations + 1):
            A, b = self._linearize(targets_base)
            delta = self.qp_step(A, b, self.lower - s, self.upper - s)
            s = np.clip(s + delta, self.lower, self.upper)
            self._kinematics.update_joints(s)
            if np.max(np.abs(delta)) < self.tolerance:
                break
        err = np.linalg.norm(self._errors(targets_base), axis=1)
        return s, err, it


class _OSQPBackend:
    """OSQP with a dense upper-triangular P and A = I, set up once and updated in place."""

    def __init__(self, shape, damping: float):
        import osqp
        import scipy.sparse as sp

        n = shape[1]
        self.n, self.damping = n, damping
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        self._rows, self._cols = rows[order], cols[order]
        self._flat = self._rows * n + self._cols  # where the CSC values sit in H.ravel()
        P = sp.csc_matrix((np.ones(rows.size), (self._rows, self._cols)), shape=(n, n))
        self.solver = osqp.OSQP()
        self.solver.setup(P=P, q=np.zeros(n), A=sp.identity(n, format="csc"), l=-np.ones(n), u=np.ones(n),
                          verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=False, warm_starting=True,
                          max_iter=10000)

    def solve(self, A, b, lo, hi):
        H = A.T @ A
        H[np.diag_indices(self.n)] += self.damping
        self.solver.update(Px=H.ravel().take(self._flat), q=-(A.T @ b), l=lo, u=hi)
        res = self.solver.solve(raise_error=False)
        if res.x is None or not np.all(np.isfinite(res.x)):
            raise RuntimeError(f"OSQP failed: {res.info.status}")
        return np.clip(res.x, lo, hi)


class _CvxpyBackend:
    """The same QP written in cvxpy (parameters, so it is compiled once), solved by OSQP."""

    def __init__(self, shape, damping: float):
        import cvxpy as cp

        m, n = shape
        self.A, self.b = cp.Parameter((m, n)), cp.Parameter(m)
        self.lo, self.hi = cp.Parameter(n), cp.Parameter(n)
        self.x = cp.Variable(n)
        cost = cp.sum_squares(self.A @ self.x - self.b) + damping * cp.sum_squares(self.x)
        self.problem = cp.Problem(cp.Minimize(cost), [self.x >= self.lo, self.x <= self.hi])

    def solve(self, A, b, lo, hi):
        self.A.value, self.b.value, self.lo.value, self.hi.value = A, b, lo, hi
        self.problem.solve(solver="OSQP", warm_start=True, eps_abs=1e-9, eps_rel=1e-9, polishing=False, max_iter=10000)
        if self.x.value is None:
            raise RuntimeError(f"cvxpy/OSQP failed: {self.problem.status}")
        return np.clip(self.x.value, lo, hi)


class _BVLSBackend:
    """The QP as bounded least squares, min |[A; √λ I] Δ − [b; 0]|², by scipy's BVLS (active set)."""

    def __init__(self, shape, damping: float):
        self.n, self.sqrt_damping = shape[1], np.sqrt(damping)

    def solve(self, A, b, lo, hi):
        from scipy.optimize import lsq_linear

        A_aug = np.vstack([A, self.sqrt_damping * np.eye(self.n)])
        b_aug = np.concatenate([b, np.zeros(self.n)])
        return np.clip(lsq_linear(A_aug, b_aug, bounds=(lo, hi), method="bvls").x, lo, hi)


def human_motion_from_robot(robot, t, base_poses, joint_positions, height: float = 1.75):
    """A human motion whose WBGR answer is known: the inverse of Eq. (5.1.1) on the synthetic skeleton.

    Each of the 13 WBGR segments of :class:`~adherent_lite.mocap.skeleton.SyntheticSkeleton` gets
    ᴵR_H^i = ᴵR_R^i(H_B, s) (ᴴR_R^i)ᵀ, with ᴴR_R from the N-pose calibration (for this skeleton,
    the robot link orientations in the robot's N-pose); the other segments copy their parent (spine,
    neck, clavicles, hands, toes), and positions follow from the pelvis at the base position.
    Retargeting the result with ``flat_feet=False, straight_head=False`` must give back
    ``joint_positions`` (except the wrist pitch/yaw, which no target observes). Used by the tests and
    the book to check the IK against ground truth.
    """
    from adherent_lite.mocap.motion import HumanMotion, chain_positions
    from adherent_lite.mocap.skeleton import SEGMENT_MAPS, SyntheticSkeleton

    sk = SyntheticSkeleton(height)
    H = np.asarray(base_poses, dtype=float)
    S = np.asarray(joint_positions, dtype=float)
    N = H.shape[0]
    if H.shape != (N, 4, 4) or S.shape != (N, robot.n_joints):
        raise ValueError(f"base_poses must be (N, 4, 4) and joint_positions (N, {robot.n_joints}); "
                         f"got {H.shape} and {S.shape}")
    reference = {seg: np.eye(3) for seg in WBGR_SEGMENTS}
    calibration = Calibration.from_reference(reference, robot)
    kin = Kinematics.from_robot(robot)
    links = [CORRESPONDENCES[seg] for seg in WBGR_SEGMENTS]
    R_seg = np.array([kin.update(H[k], S[k]).frame_poses(links)[:, :3, :3] for k in range(N)])
    R_seg = R_seg @ np.swapaxes(calibration.rotations, 1, 2)[None]
    R = np.zeros((N, len(sk.names), 3, 3))
    for j, name in enumerate(sk.names):
        if name in WBGR_SEGMENTS:
            R[:, j] = R_seg[:, WBGR_SEGMENTS.index(name)]
        else:
            R[:, j] = R[:, sk.parents[j]]
    pelvis = H[:, :3, 3] + np.array([0.0, 0.0, sk.standing_pelvis_height - 0.6])
    positions = chain_positions(sk.parents, sk.offsets, pelvis, R)
    return HumanMotion(t=t, names=sk.names, parents=sk.parents, positions=positions, orientations=R,
                       offsets=sk.offsets, is_end_site=sk.is_end_site, segment_map=SEGMENT_MAPS["xsens"],
                       source="human motion made from a known iCub trajectory",
                       metadata={"format": "ground_truth"})
