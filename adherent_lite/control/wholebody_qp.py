"""Whole-body velocity QP of thesis §6.2 (Eqs. 6.2.1–6.2.2) on top of the fast kinematics.

Taught in ``book/09_adherent_walking.ipynb``.

The decision variable is the mixed system velocity (Eq. 1.2.16) restricted to the controlled joints,
x = [ᴵṗ_B; ᴵω_B; ṡ_c] (6 + n_c); every other joint keeps zero velocity. Tasks (thesis §6.1.3):

* **hard** (equalities): both feet SE(3) (Eq. 6.1.15), J_F ν = [ṗ_F*; ω_F*] with
  ṗ* = ṗ_ref + K_p (p_ref − p) (Eq. 6.1.16), ω* = ω_ref + K_ω log(R_ref Rᵀ) (Eq. 6.1.17); and the
  CoM, the linear part of the centroidal momentum task (Eq. 6.1.12b with Eq. 6.1.13 divided by the
  mass): J_CoM ν = ẋ_ref + K_CoM (x_ref − x).
* **soft** (cost): the torso roll/pitch SO(3) task (Eq. 6.1.15b, only the two tilt components of
  the angular velocity, yaw left free) and the postural (Eq. 6.1.18) ṡ_c = ṡ* = ṡ_ref + K_s (s_ref − s)
  (Eq. 6.1.19), with weights Λ_T, Λ_s.
* **bounds**: joint velocity limits and the position limits as velocity bounds over one period,
  (s_min − s)/dt ≤ ṡ ≤ (s_max − s)/dt.

The QP of Eq. (6.2.2), min ½ xᵀ P x + qᵀ x s.t. A x = b, l ≤ x_s ≤ u, with P = 2 Σ JᵀΛJ (plus
``regularization`` · I so that dense active-set solvers see a positive-definite Hessian: the base
velocity has no cost of its own; measured, with 1e-8 and no torso task daqp reported a feasible
standing problem primal infeasible, with 1e-6 it solves it as OSQP and proxsuite do), is solved
by one of :data:`SOLVERS` (``"daqp"`` by default, chosen by measurement in
``benchmarks/bench_walking.py``; OSQP is the thesis' choice [Stellato et al., 2020]); each solver
object is built once and warm-started from the previous solution. A problem the solver reports
infeasible raises :class:`QPInfeasibleError` naming the solver status: never a silent wrong answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adherent_lite import rigid
from adherent_lite.checks import as_array, as_choice, as_positive

SOLVERS = ("daqp", "osqp", "proxsuite")
FEET_FRAMES = ("l_sole", "r_sole")

__all__ = ["SOLVERS", "QPGains", "FootTarget", "QPInfeasibleError", "WholeBodyQP", "tilt_error"]


class QPInfeasibleError(RuntimeError):
    """The whole-body QP has no solution (e.g. hard-task targets beyond the joint bounds)."""


@dataclass(frozen=True)
class QPGains:
    """Task gains and weights (ADHERENT's values; thesis §6.2)."""

    foot_linear: float = 7.5
    foot_angular: float = 10.0
    com: float = 1.0
    torso: float = 10.0
    torso_weight: float = 10.0
    postural: float = 7.0
    postural_weight: float = 1.0


@dataclass(frozen=True)
class FootTarget:
    """Reference of a foot frame: pose ᴵH_F (4, 4) and mixed velocity [ṗ; ω] (6,)."""

    pose: np.ndarray
    velocity: tuple = (0.0,) * 6


def tilt_error(R: np.ndarray, up_axis: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) that brings the body axis ``up_axis`` (body coordinates) of R onto e₃.

    For a tilt θ about a horizontal axis a this is θ a, the roll/pitch part of log(R_ref Rᵀ)
    (Eq. 6.1.17) with R_ref the yaw-preserving upright orientation; its z component is 0.

    >>> tilt_error(np.eye(3), np.array([0.0, 0.0, 1.0])).tolist()
    [0.0, 0.0, 0.0]
    """
    u = R @ up_axis
    axis = np.array([u[1], -u[0], 0.0])  # u × e₃
    s = math.hypot(u[0], u[1])
    angle = math.atan2(s, u[2])
    return axis * (angle / s) if s > 1e-12 else np.zeros(3)


class WholeBodyQP:
    """The QP of Eq. (6.2.2) for a free-floating robot given by a :class:`~adherent_lite.kinematics.Kinematics`.

    ``controlled`` joint indices (into ``kinematics.joint_names``); ``dt`` the control period [s]
    (position limits); ``lower``, ``upper`` joint position limits (n,) of the whole robot;
    ``velocity_limit`` [rad/s] scalar or (n_c,); ``torso_frame`` and its ``torso_up`` axis (body
    coordinates of the axis to keep vertical); ``solver`` one of :data:`SOLVERS`.

    :meth:`solve` returns the mixed ν (6 + n) with zeros on the uncontrolled joints.
    """

    def __init__(self, kinematics, controlled, dt, lower, upper, *, torso_frame="chest", torso_up=None,
                 gains: QPGains = QPGains(), velocity_limit=np.pi, solver="daqp", feet=FEET_FRAMES,
                 regularization=1e-6):
        self.kin = kinematics
        n = kinematics.n_joints
        self.controlled = np.asarray(controlled, dtype=int)
        if self.controlled.ndim != 1 or not len(self.controlled) or self.controlled.min() < 0 or self.controlled.max() >= n:
            raise ValueError(f"controlled must be a non-empty list of joint indices in [0, {n}); got {controlled!r}")
        self.nc = len(self.controlled)
        self.nx = 6 + self.nc
        self.columns = np.r_[np.arange(6), 6 + self.controlled]
        self.dt = as_positive(dt, "dt")
        self.lower = as_array(lower, (n,), "lower")[self.controlled]
        self.upper = as_array(upper, (n,), "upper")[self.controlled]
        self.velocity_limit = np.broadcast_to(as_array(velocity_limit, np.shape(velocity_limit), "velocity_limit"),
                                              (self.nc,)).astype(float)
        if np.any(self.velocity_limit <= 0):
            raise ValueError(f"velocity_limit must be > 0; got {velocity_limit!r}")
        self.torso_frame, self.feet = torso_frame, tuple(feet)
        kinematics.frame_index(torso_frame)
        for f in self.feet:
            kinematics.frame_index(f)
        self.torso_up = np.array([0.0, 0.0, 1.0]) if torso_up is None else as_array(torso_up, (3,), "torso_up")
        self.gains = gains
        self.solver = as_choice(solver, "solver", SOLVERS)
        self.regularization = as_positive(regularization, "regularization", allow_zero=True)
        self.n_eq = 6 * len(self.feet) + 3
        self._perm = np.r_[np.arange(6, self.nx), np.arange(6)]
        self._backend = None
        self.last = None

    # ---- building Eq. (6.2.2) ------------------------------------------------------------------
    def build(self, feet_targets, com_ref, com_dot_ref, s_ref, s_dot_ref, torso=True):
        """(P, q, A, b, lb, ub) of the QP at the kinematics' current state (call ``kinematics.update`` first).

        ``feet_targets`` a sequence of :class:`FootTarget` (one per ``feet`` frame); ``com_ref``,
        ``com_dot_ref`` (3,); ``s_ref``, ``s_dot_ref`` (n,) the postural reference (whole robot);
        ``torso`` False drops the torso roll/pitch task (thesis §6.3.2: off while crouching), True keeps
        it at its weight Λ_T, a number in [0, 1] scales that weight (the walking controller brings the
        task back gradually after a crouch, :attr:`~adherent_lite.walking.controller.Gains.torso_return`).
        """
        if isinstance(torso, str) or not isinstance(torso, (bool, np.bool_, int, float, np.floating)) \
                or not 0.0 <= float(torso) <= 1.0:
            raise ValueError(f"torso must be True, False or a weight share in [0, 1]; got {torso!r}")
        kin, g, cols = self.kin, self.gains, self.columns
        n = kin.n_joints
        if len(feet_targets) != len(self.feet):
            raise ValueError(f"feet_targets must hold {len(self.feet)} FootTarget; got {len(feet_targets)}")
        com_ref = _vector(com_ref, (3,), "com_ref")
        com_dot_ref = _vector(com_dot_ref, (3,), "com_dot_ref")
        s_ref = _vector(s_ref, (n,), "s_ref")[self.controlled]
        s_dot_ref = _vector(s_dot_ref, (n,), "s_dot_ref")[self.controlled]
        A = np.empty((self.n_eq, self.nx))
        b = np.empty(self.n_eq)
        for k, (frame, target) in enumerate(zip(self.feet, feet_targets)):
            H_ref = _pose(target.pose, f"feet_targets[{k}].pose")
            v_ref = _vector(target.velocity, (6,), f"feet_targets[{k}].velocity")
            H = kin.frame_pose(frame)
            A[6 * k:6 * k + 6] = kin.jacobian(frame)[:, cols]
            b[6 * k:6 * k + 3] = v_ref[:3] + g.foot_linear * (H_ref[:3, 3] - H[:3, 3])  # Eq. (6.1.16)
            b[6 * k + 3:6 * k + 6] = v_ref[3:] + g.foot_angular * _log3(H_ref[:3, :3] @ H[:3, :3].T)  # (6.1.17)
        A[-3:] = kin.com_jacobian()[:, cols]
        b[-3:] = com_dot_ref + g.com * (com_ref - kin.com())  # Eq. (6.1.13) / m

        J_t = kin.jacobian(self.torso_frame)[3:5, cols]  # roll/pitch rows of the angular velocity
        w_t = g.torso * tilt_error(kin.frame_pose(self.torso_frame)[:3, :3], self.torso_up)[:2]
        s_dot_star = s_dot_ref + g.postural * (s_ref - kin.s[self.controlled])  # Eq. (6.1.19)
        w_torso = g.torso_weight * float(torso)
        P = 2 * w_torso * J_t.T @ J_t
        P[6:, 6:] += 2 * g.postural_weight * np.eye(self.nc)
        P[np.diag_indices(self.nx)] += self.regularization
        q = -2 * w_torso * J_t.T @ w_t
        q[6:] -= 2 * g.postural_weight * s_dot_star
        s = kin.s[self.controlled]
        lb = np.maximum(-self.velocity_limit, (self.lower - s) / self.dt)
        ub = np.minimum(self.velocity_limit, (self.upper - s) / self.dt)
        lb = np.minimum(lb, ub)  # a joint already beyond a limit may only move back
        return P, q, A, b, lb, ub

    def solve(self, feet_targets, com_ref, com_dot_ref, s_ref, s_dot_ref, torso=True) -> np.ndarray:
        """Mixed ν* (6 + n) of Eq. (6.2.2) at the current state (``torso`` as in :meth:`build`);
        raises :class:`QPInfeasibleError`."""
        P, q, A, b, lb, ub = self.build(feet_targets, com_ref, com_dot_ref, s_ref, s_dot_ref, torso)
        x = self.solve_qp(P, q, A, b, lb, ub)
        nu = np.zeros(6 + self.kin.n_joints)
        nu[self.columns] = x
        return nu

    # ---- the solvers ---------------------------------------------------------------------------
    def solve_qp(self, P, q, A, b, lb, ub) -> np.ndarray:
        """min ½xᵀPx + qᵀx s.t. Ax = b, lb ≤ x[6:] ≤ ub with :attr:`solver`, warm-started."""
        x = getattr(self, f"_solve_{self.solver}")(P, q, A, b, lb, ub)
        self.last = x
        return x

    def _solve_daqp(self, P, q, A, b, lb, ub):
        """``daqp.solve``: its simple bounds act on the leading variables, so x is reordered [ṡ_c; base]."""
        import daqp

        nc = self.nc
        perm = self._perm
        if self._backend is None:
            sense = np.zeros(nc + self.n_eq, dtype=np.intc)
            sense[nc:] = 5  # equality rows
            self._backend = sense
        sense = self._backend
        x, _, flag, info = daqp.solve(P[np.ix_(perm, perm)], q[perm], A[:, perm], np.r_[ub, b], np.r_[lb, b],
                                      sense.copy())
        if flag < 1:
            raise QPInfeasibleError(f"daqp exit flag {flag} ({_DAQP_FLAGS.get(flag, 'unknown')})")
        sense[:nc] = np.where(np.asarray(info["lam"])[:nc] != 0, 1, 0)  # warm start: the last active bounds
        out = np.empty(self.nx)
        out[perm] = x
        return out

    def _solve_osqp(self, P, q, A, b, lb, ub):
        """``osqp.OSQP``: set up once on a fixed sparsity pattern, then ``update`` + ``solve`` (warm-started)."""
        C = np.vstack([A, np.c_[np.zeros((self.nc, 6)), np.eye(self.nc)]])
        l, u = np.r_[b, lb], np.r_[b, ub]
        if self._backend is None:
            import osqp
            from scipy import sparse

            self._patterns = (sparse.csc_matrix(np.triu(np.ones_like(P))), sparse.csc_matrix(np.vstack([np.ones_like(A), C[self.n_eq:]])))
            solver = osqp.OSQP()
            solver.setup(P=_on_pattern(self._patterns[0], P), q=q, A=_on_pattern(self._patterns[1], C), l=l, u=u,
                         eps_abs=1e-7, eps_rel=1e-7, polishing=True, verbose=False, max_iter=20000)
            self._backend = solver
        else:
            self._backend.update(q=q, l=l, u=u, Px=_on_pattern(self._patterns[0], P).data,
                                 Ax=_on_pattern(self._patterns[1], C).data)
        res = self._backend.solve(raise_error=False)
        status = res.info.status
        if status != "solved" or res.x is None or not np.all(np.isfinite(res.x)):
            raise QPInfeasibleError(f"osqp status {status!r}")
        return np.array(res.x)

    def _solve_proxsuite(self, P, q, A, b, lb, ub):
        import proxsuite

        C = np.c_[np.zeros((self.nc, 6)), np.eye(self.nc)]
        if self._backend is None:
            qp = proxsuite.proxqp.dense.QP(self.nx, self.n_eq, self.nc)
            qp.settings.eps_abs = 1e-8
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.init(P, q, A, b, C, lb, ub)
            self._backend = qp
        else:
            self._backend.update(P, q, A, b, C, lb, ub)
        qp = self._backend
        qp.solve()
        status = qp.results.info.status
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise QPInfeasibleError(f"proxsuite status {status}")
        return np.array(qp.results.x)


_DAQP_FLAGS = {-1: "primal infeasible", -2: "cycling", -3: "unbounded", -4: "iteration limit",
               -5: "nonconvex", -6: "initial working set overdetermined", 0: "soft optimal", 2: "soft optimal"}


def _pose(H, name: str) -> np.ndarray:
    """H as a rigid transform; the fast test (finite, RᵀR = I to 1e-6, det > 0) falls back on
    ``rigid.as_transform`` for the precise error."""
    H = np.asarray(H, dtype=float)
    if H.shape == (4, 4) and np.isfinite(H).all() and np.abs(H[:3, :3].T @ H[:3, :3] - np.eye(3)).max() < 1e-6 \
            and np.linalg.det(H[:3, :3]) > 0 and H[3].tolist() == [0.0, 0.0, 0.0, 1.0]:
        return H
    return rigid.as_transform(H, name)


def _vector(x, shape, name: str) -> np.ndarray:
    """x as a finite float array of ``shape`` (fast path; ``checks.as_array`` gives the precise error)."""
    y = np.asarray(x, dtype=float)
    if y.shape == shape and np.isfinite(y).all():
        return y
    return as_array(x, shape, name)


def _log3(R: np.ndarray) -> np.ndarray:
    """log(R) of SO(3) (the same as ``rigid.log_so3``, without its validation); peer ``pinocchio.log3``."""
    import pinocchio as pin

    return np.asarray(pin.log3(R))


def _on_pattern(pattern, M):
    """A csc matrix with ``pattern``'s sparsity holding the values of dense ``M`` (OSQP keeps the pattern)."""
    out = pattern.copy()
    cols = np.repeat(np.arange(out.shape[1]), np.diff(out.indptr))
    out.data = M[out.indices, cols].astype(float)
    return out
