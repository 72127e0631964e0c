"""Simplified models of a walking robot: LIP, ZMP, DCM, eCMP and VRP (thesis §1.3).

Taught in ``book/03_lip_zmp_dcm.ipynb``.

* Linear Inverted Pendulum (§1.3.1): ω from the CoM height, the contact force of the pendulum
  (Eq. 1.3.2, with the corrected vertical sign), the state-space model (Eq. 1.3.6), its exact
  discretization and the closed-form solution of Eq. (1.3.5) for a constant ZMP.
* Zero Moment Point (§1.3.2): local ZMP of one contact wrench (Eq. 1.3.11), global ZMP of several
  coplanar contacts (Eqs. 1.3.13–1.3.14) and the support polygon (convex hull of the contact
  patches, with a safety margin).
* Divergent Component of Motion (§1.3.3): DCM (Eq. 1.3.16), eCMP (Eq. 1.3.19 with α = m/b²),
  VRP (Eq. 1.3.22, corrected sign) and the planar DCM/CoM dynamics (Eqs. 1.3.25–1.3.26).

This is a low layer: it knows nothing about iCub. Foot rectangles come in as corner arrays (for
iCub, ``robots.icub().sole_rectangle("left").corners()``).

Errata (``docs/architecture.md`` §5), all checked numerically in ``book/03_lip_zmp_dcm.ipynb``:

* Eq. (1.3.2c) prints ``f_z = −m|g|`` and hypothesis 3 of §1.3.1 prints the height as
  ``e3ᵀ(x_p − x_CoM)``. Both signs are flipped: the CoM is *above* the contact,
  ``x̄ᶻ = e3ᵀ(x_CoM − x_p) > 0``, and the ground pushes *up*, ``f_z = +m|g|`` (otherwise
  m z̈ = f_z − m|g| = −2m|g| ≠ 0). :func:`lip_contact_force` uses the corrected signs.
* Eq. (1.3.6) prints the input matrix as B = [0, ω²]; Eq. (1.3.5), ẍ = ω²(x − x_p), gives
  B = [0, −ω²] (a ZMP ahead of the CoM pushes it back). :func:`lip_state_space` returns the latter.
* Eq. (1.3.22) with g the gravity vector [0, 0, −|g|] must read ``x_VRP = x_eCMP − b² g``
  (the VRP lies b²|g| *above* the eCMP, as the text says); the printed ``+ b² g`` contradicts
  Eq. (1.3.21)–(1.3.23). :func:`vrp` uses the corrected sign.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array, as_positive, as_scalar

GRAVITY = 9.81
GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])
PATCH_SHAPES = [("K", 2), ("K", 3)]  # contact-patch corners: planar, or 3D with the z column ignored

__all__ = [
    "GRAVITY",
    "GRAVITY_VECTOR",
    "omega_from_height",
    "lip_contact_force",
    "lip_state_space",
    "lip_discrete",
    "lip_solution",
    "lip_step",
    "zmp_local",
    "zmp_global",
    "place_points",
    "SupportPolygon",
    "dcm",
    "ecmp",
    "vrp",
    "dcm_velocity",
    "com_velocity",
    "zmp_from_dcm",
]


# --- §1.3.1 linear inverted pendulum -----------------------------------------------------------
def omega_from_height(com_height, gravity=GRAVITY) -> float:
    """LIP time constant ω = √(|g| / x̄ᶻ) [1/s] (text below Eq. 1.3.2).

    ``com_height`` is x̄ᶻ = e3ᵀ(x_CoM − x_p) > 0, the CoM height above the contact plane
    (hypothesis 3 of §1.3.1 with the corrected sign).

    >>> round(omega_from_height(0.53), 4)
    4.3023
    """
    return float(np.sqrt(as_positive(gravity, "gravity") / as_positive(com_height, "com_height")))


def lip_contact_force(com, contact, mass, gravity=GRAVITY) -> np.ndarray:
    """Contact force of the LIP, ₚf (Eq. 1.3.2), for a CoM ``com`` (3,) and contact point ``contact`` (3,).

    ₚf = m ω² (x_CoM − x_p) with ω² = |g| / e3ᵀ(x_CoM − x_p): the force points from the contact to
    the CoM (Eq. 1.3.1b) and its vertical component is ``+m|g|`` (erratum Eq. 1.3.2c), so that
    m ẍ_CoM = ₚf + m g has zero vertical component (hypothesis 3). Raises ValueError when the
    CoM is not above the contact (corrected hypothesis 3).

    >>> lip_contact_force([0.1, 0.0, 0.5], [0.0, 0.0, 0.0], mass=1.0)
    array([1.962, 0.   , 9.81 ])
    """
    com = as_array(com, (3,), "com")
    contact = as_array(contact, (3,), "contact")
    mass = as_positive(mass, "mass")
    height = com[2] - contact[2]
    if height <= 0.0:
        raise ValueError(
            f"the CoM must be above the contact point (e3^T (x_CoM - x_p) > 0); got height {height:.6g}"
        )
    omega2 = as_positive(gravity, "gravity") / height
    return mass * omega2 * (com - contact)


def lip_state_space(omega) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the per-axis LIP state space ẋ = A x + B x_p, x = [x_LIP; ẋ_LIP] (Eq. 1.3.6).

    The eigenvalues of A are ±ω, so the equilibrium x_LIP = x_p (Eq. 1.3.7) is unstable.
    B = [0, −ω²] follows from Eq. (1.3.5); the printed B = [0, ω²] has the wrong sign (erratum).

    >>> A, B = lip_state_space(2.0)
    >>> np.linalg.eigvals(A)
    array([ 2., -2.])
    """
    w = as_positive(omega, "omega")
    return np.array([[0.0, 1.0], [w * w, 0.0]]), np.array([0.0, -w * w])


def lip_discrete(omega, dt) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (A_d, B_d) of Eq. (1.3.6) for a sample time ``dt``.

    x_{k+1} = A_d x_k + B_d x_p,k with A_d = e^{A dt} = [[cosh, sinh/ω], [ω sinh, cosh]](ω dt) and
    B_d = [1 − cosh, −ω sinh](ω dt): exact when the ZMP is constant over each sample. Peer:
    ``scipy.linalg.expm`` of the augmented matrix [[A, B], [0, 0]] (checked in tests/test_lip.py).
    """
    w = as_positive(omega, "omega")
    dt = as_positive(dt, "dt")
    c, s = np.cosh(w * dt), np.sinh(w * dt)
    return np.array([[c, s / w], [w * s, c]]), np.array([1.0 - c, -w * s])


def lip_solution(com, com_dot, zmp, omega, t) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form solution of the LIP (Eq. 1.3.5) for a constant ZMP, at elapsed times ``t``.

    x(t) = x_p + (x₀ − x_p) cosh ωt + ẋ₀/ω sinh ωt,  ẋ(t) = ω (x₀ − x_p) sinh ωt + ẋ₀ cosh ωt.
    ``com``, ``com_dot`` and ``zmp`` are planar (..., 2) arrays that broadcast together; ``t`` is a
    scalar or an array of times ≥ 0 (output shape ``t.shape + broadcast shape``).

    >>> x, v = lip_solution([0.01, 0.0], [0.0, 0.0], [0.0, 0.0], omega=3.0, t=1.0)
    >>> bool(np.isclose(x[0], 0.01 * np.cosh(3.0)))
    True
    """
    com = as_array(com, (..., 2), "com")
    com_dot = as_array(com_dot, (..., 2), "com_dot")
    zmp = as_array(zmp, (..., 2), "zmp")
    w = as_positive(omega, "omega")
    t = as_array(t, (...,), "t")
    if np.any(t < 0):
        raise ValueError("t must be >= 0 (elapsed time since the initial state)")
    shape = np.broadcast_shapes(com.shape, com_dot.shape, zmp.shape)
    tt = t.reshape(t.shape + (1,) * len(shape))
    c, s = np.cosh(w * tt), np.sinh(w * tt)
    d = com - zmp
    return zmp + d * c + com_dot / w * s, w * d * s + com_dot * c


def lip_step(com, com_dot, zmp, omega, dt) -> tuple[np.ndarray, np.ndarray]:
    """One exact sample of the LIP with the ZMP held constant over ``dt`` (:func:`lip_discrete`).

    >>> x, v = lip_step([0.0, 0.0], [0.1, 0.0], [0.0, 0.0], omega=3.0, dt=0.01)
    >>> bool(np.isclose(x[0], 0.1 / 3.0 * np.sinh(0.03)))
    True
    """
    as_positive(dt, "dt")
    return lip_solution(com, com_dot, zmp, omega, dt)


# --- §1.3.2 zero moment point ------------------------------------------------------------------
def zmp_local(wrench, plane_height=0.0, min_normal_force=1e-9) -> np.ndarray:
    """Local ZMP ᴮx_ZMP (2,) of a contact wrench ᴮf = [f; μ] (6,) expressed in the body frame B (Eq. 1.3.11).

    The wrench is the resultant contact force and torque about o_B (Eq. 1.3.9), ordered
    [force; torque]. With the contact plane at ``plane_height`` = 0 in B this is Eq. (1.3.11):
    ᴮx_ZMP = [−μʸ/fᶻ, μˣ/fᶻ]. For a plane z = h in B (e.g. iCub's sole patch sits 1 cm below the
    ``*_sole`` origin) the point of the plane with zero tangential moment is
    [(h fˣ − μʸ)/fᶻ, (h fʸ + μˣ)/fᶻ]. Accepts a batch (..., 6). Raises ValueError when the normal
    force fᶻ is not positive (no ZMP exists: the body is not pushed by the contact).

    >>> zmp_local([0.0, 0.0, 100.0, 2.0, -3.0, 0.0])
    array([0.03, 0.02])
    """
    w = as_array(wrench, (..., 6), "wrench")
    h = as_scalar(plane_height, "plane_height")
    fz = w[..., 2]
    if np.any(fz <= min_normal_force):
        raise ValueError(
            f"wrench normal force f_z must be > {min_normal_force:g} for the ZMP to exist (Eq. 1.3.11); "
            f"got min f_z = {float(np.min(fz)):.6g}"
        )
    return np.stack([(h * w[..., 0] - w[..., 4]) / fz, (h * w[..., 1] + w[..., 3]) / fz], axis=-1)


def zmp_global(wrenches, transforms, plane_height=0.0, tol=1e-6) -> np.ndarray:
    """Global ZMP ᴵx_ZMP_g (2,) of n_c coplanar contacts (Eqs. 1.3.13–1.3.14).

    ``wrenches`` (n_c, 6) holds each link's contact wrench ᴸᵏf_k = [f; μ] in its own frame L_k;
    ``transforms`` (n_c, 4, 4) the poses ᴵH_{L_k}. The local ZMPs (Eq. 1.3.11, contact plane at
    ``plane_height`` in every L_k) are averaged with weights ᴸᵏf_kᶻ / fᶻ, computed in the product
    form ᴸᵏx_ZMP_k ᴸᵏf_kᶻ so that a contact carrying no load (fᶻ_k = 0) simply drops out.

    Eq. (1.3.13) assumes the contact patches lie on one horizontal plane: every L_k must have its z
    axis vertical and its contact plane at the same height (ValueError otherwise), and every
    fᶻ_k ≥ 0 with a positive total. Peer: the ZMP of the total wrench about the inertial origin
    (checked in tests/test_lip.py).
    """
    W = as_array(wrenches, ("n_c", 6), "wrenches")
    n_c = W.shape[0]
    H = as_array(transforms, (n_c, 4, 4), "transforms", what=f"a ({n_c}, 4, 4) array, one per wrench")
    from adherent_lite.rigid import as_transform

    for k in range(H.shape[0]):
        as_transform(H[k], name=f"transforms[{k}]")
    h = as_scalar(plane_height, "plane_height")
    if np.max(np.abs(H[:, :3, 2] - np.array([0.0, 0.0, 1.0]))) > tol:
        raise ValueError("zmp_global (Eq. 1.3.13) needs every contact frame's z axis vertical (flat, coplanar contacts)")
    heights = H[:, 2, 3] + h
    if np.ptp(heights) > tol:
        raise ValueError(f"zmp_global (Eq. 1.3.13) needs coplanar contacts; contact-plane heights differ: {heights}")
    fz = W[:, 2]
    if np.any(fz < 0):
        raise ValueError(f"every contact normal force f_z must be >= 0 (unilateral contacts); got {fz}")
    total = fz.sum()  # Eq. (1.3.14)
    if total <= 0:
        raise ValueError("the total normal force must be positive for the global ZMP to exist")
    weighted_local = np.stack([h * W[:, 0] - W[:, 4], h * W[:, 1] + W[:, 3]], axis=-1)  # x_ZMP_k * f_z,k
    world = np.einsum("kij,kj->ki", H[:, :2, :2], weighted_local) + H[:, :2, 3] * fz[:, None]
    return world.sum(axis=0) / total


def place_points(points, position=(0.0, 0.0), yaw=0.0) -> np.ndarray:
    """Planar points (K, 2) of a foot patch given in the foot frame, placed at ``position`` with ``yaw``.

    ``points`` may be (K, 2) or (K, 3) (the z column is dropped), e.g. ``rect.corners()`` of a
    ``robots.FootRectangle``.

    >>> place_points([[1.0, 0.0]], position=(0.5, 0.0), yaw=np.pi / 2).round(12)
    array([[0.5, 1. ]])
    """
    p = as_array(points, PATCH_SHAPES, "points")
    position = as_array(position, (2,), "position")
    yaw = as_scalar(yaw, "yaw")
    c, s = np.cos(yaw), np.sin(yaw)
    return p[:, :2] @ np.array([[c, s], [-s, c]]) + position


class SupportPolygon:
    """Convex hull of planar contact points (the support polygon of §1.3.2), with a safety margin.

    ``points`` (K, 2) or a sequence of (K_i, 2/3) corner arrays (one per foot, already placed in the
    inertial frame, e.g. with :func:`place_points`). ``margin`` ≥ 0 shrinks the polygon: a point is
    accepted by :meth:`contains` when it is at least ``margin`` inside every edge. The hull comes
    from ``scipy.spatial.ConvexHull``; ``vertices`` are counter-clockwise.

    >>> poly = SupportPolygon([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], margin=0.1)
    >>> poly.contains([[0.5, 0.5], [0.05, 0.5], [2.0, 0.0]]).tolist()
    [True, False, False]
    >>> round(float(poly.depth([0.5, 0.2])), 6)
    0.2
    """

    def __init__(self, points, margin=0.0):
        if isinstance(points, (list, tuple)) and len(points) and np.ndim(points[0]) == 2:
            pts = np.vstack([as_array(p, PATCH_SHAPES, f"points[{i}]")[:, :2] for i, p in enumerate(points)])
        else:
            pts = as_array(points, PATCH_SHAPES, "points")[:, :2]
        margin = as_scalar(margin, "margin")
        if margin < 0:
            raise ValueError(f"margin must be >= 0; got {margin}")
        from scipy.optimize import linprog
        from scipy.spatial import ConvexHull, QhullError

        try:
            hull = ConvexHull(pts)
        except (QhullError, ValueError) as err:
            raise ValueError(
                f"points must span a 2D region (at least 3 non-collinear points); got {pts.shape[0]} points"
            ) from err
        self.margin = margin
        self.vertices = pts[hull.vertices]  # counter-clockwise for 2D hulls
        # Half-planes n·x <= d with unit outward normals n (scipy: n·x + off <= 0).
        self.normals = hull.equations[:, :2]
        self.offsets = -hull.equations[:, 2]
        # Radius of the largest inscribed disc (Chebyshev centre, a 3-variable LP): the largest usable margin.
        lp = linprog(c=[0.0, 0.0, -1.0], A_ub=np.column_stack([self.normals, np.ones(len(self.offsets))]),
                     b_ub=self.offsets, bounds=[(None, None), (None, None), (0.0, None)])
        self.inradius = float(-lp.fun)
        if margin >= self.inradius:
            raise ValueError(f"margin {margin} leaves no room inside the support polygon (inradius {self.inradius:.4g})")

    def depth(self, points) -> np.ndarray | float:
        """Distance inside the hull (positive inside; for inside points the exact distance to the boundary).

        Outside, the value is minus the largest edge violation (a lower bound on the distance).
        The margin is not subtracted.
        """
        p = as_array(points, (..., 2), "points")
        d = np.min(self.offsets - p @ self.normals.T, axis=-1)
        return d if p.ndim > 1 else float(d)

    def contains(self, points) -> np.ndarray | bool:
        """True where a point lies at least ``margin`` inside the hull (a (..., 2) array or one point)."""
        d = self.depth(points)
        return d >= self.margin if np.ndim(d) else bool(d >= self.margin)

    def shrunk_vertices(self) -> np.ndarray:
        """Vertices (CCW) of the polygon shrunk by ``margin``: the hull of the offset-edge intersections inside it."""
        from scipy.spatial import ConvexHull

        n, d = self.normals, self.offsets - self.margin
        corners = []
        for i in range(len(n)):
            for j in range(i + 1, len(n)):
                M = np.stack([n[i], n[j]])
                if abs(np.linalg.det(M)) > 1e-12:
                    x = np.linalg.solve(M, [d[i], d[j]])
                    if np.all(n @ x <= d + 1e-12):
                        corners.append(x)
        corners = np.array(corners)
        return corners[ConvexHull(corners).vertices]


# --- §1.3.3 divergent component of motion ------------------------------------------------------
def dcm(com, com_dot, omega) -> np.ndarray:
    """DCM ξ = x_CoM + b ẋ_CoM with b = 1/ω (Eq. 1.3.16; planar LIP form Eq. 1.3.24).

    Works for planar (..., 2) or 3D (..., 3) CoM states. Peer name: capture point.

    >>> dcm([0.0, 0.0], [0.3, 0.0], omega=3.0)
    array([0.1, 0. ])
    """
    com = as_array(com, [(..., 2), (..., 3)], "com")
    com_dot = as_array(com_dot, [(..., 2), (..., 3)], "com_dot")
    if com_dot.shape[-1] != com.shape[-1]:
        raise ValueError(f"com and com_dot must be (..., 2) or (..., 3) arrays of the same size; got {com.shape}, {com_dot.shape}")
    return com + com_dot / as_positive(omega, "omega")


def ecmp(com, force, mass, b) -> np.ndarray:
    """eCMP of the force-to-point map ᴳf = (m/b²)(x_CoM − x_eCMP) (Eq. 1.3.19 with α = m/b²).

    ``force`` (3,) is the sum of the external (contact) forces; returns x_CoM − b² f/m.
    """
    com = as_array(com, (..., 3), "com")
    force = as_array(force, (..., 3), "force")
    return com - as_positive(b, "b") ** 2 * force / as_positive(mass, "mass")


def vrp(ecmp_point, b, gravity_vector=GRAVITY_VECTOR) -> np.ndarray:
    """VRP x_VRP = x_eCMP − b² g with g the gravity *vector* [0, 0, −|g|] (Eq. 1.3.22, corrected sign).

    The VRP lies b²|g| above the eCMP. With this sign the DCM obeys ξ̇ = (ξ − x_VRP)/b
    (Eq. 1.3.23); the printed ``x_eCMP + b² g`` does not (see the module docstring).

    >>> vrp([0.0, 0.0, 0.0], b=0.1)
    array([0.    , 0.    , 0.0981])
    """
    e = as_array(ecmp_point, (..., 3), "ecmp")
    g = as_array(gravity_vector, (3,), "gravity_vector")
    return e - as_positive(b, "b") ** 2 * g


def dcm_velocity(dcm_point, zmp, omega) -> np.ndarray:
    """Planar DCM dynamics ξ̇ = ω (ξ − x_ZMP) (Eq. 1.3.25): the ZMP repels the DCM."""
    return as_positive(omega, "omega") * (as_array(dcm_point, (..., 2), "dcm") - as_array(zmp, (..., 2), "zmp"))


def com_velocity(com, dcm_point, omega) -> np.ndarray:
    """Planar CoM dynamics ẋ = −ω (x − ξ) (Eq. 1.3.26): the CoM follows the DCM (stable)."""
    return -as_positive(omega, "omega") * (as_array(com, (..., 2), "com") - as_array(dcm_point, (..., 2), "dcm"))


def zmp_from_dcm(dcm_point, dcm_dot, omega) -> np.ndarray:
    """ZMP implied by a DCM trajectory, x_ZMP = ξ − ξ̇/ω (Eq. 1.3.25 solved for the ZMP)."""
    return as_array(dcm_point, (..., 2), "dcm") - as_array(dcm_dot, (..., 2), "dcm_dot") / as_positive(omega, "omega")
