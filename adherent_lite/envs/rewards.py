"""Reward of the push-recovery environment: RBF kernels and the 12 terms of Table 4.2 (thesis §4.1.2).

Each reward component compares a *measurement* x with a *target* x* through a radial basis function
kernel (Eq. 4.1.5), ``K(x, x*) = exp(-gamma ||x - x*||^2)`` in [0, 1], whose bandwidth gamma is set
by a *cutoff* x_c: at distance x_c the kernel equals a small epsilon (Eq. 4.1.8). The total reward is
the weighted sum of the kernels (Eq. 4.1.10), with boolean components entering as 0/1.

Errata (docs/architecture.md lists them all), verified against the printed text:

* **Eq. (4.1.7)** prints ``gamma = ln(eps) / x_c^2``. For eps < 1 that bandwidth is negative, so
  ``K = exp(+|gamma| d^2) >= 1`` grows without bound and at d = x_c equals 1/eps, contradicting both
  Eq. (4.1.5) (K in [0, 1]) and Eq. (4.1.8) (K = eps at the cutoff). The consistent bandwidth is
  ``gamma = -ln(eps) / x_c^2`` (:func:`rbf_bandwidth`).
* **Table 4.2** lists ``v_CoM^z`` as the value of the *horizontal* CoM velocity term and
  ``v_CoM^xy`` as the value of the *vertical* one; the text (and the targets: a planar vector for the
  first, a scalar 0 for the second) says the reverse. The cells are swapped back here.
* **Table 4.2** prints the horizontal-velocity target as ``omega (p_CoM^xy - p_SP)``, a vector from
  the support-polygon centre *to* the CoM projection, while the text describes a target pointing from
  the CoM projection *to* the centre of the support polygon. We use the text's
  ``omega (p_SP - p_CoM^xy)``, the only sign that drives the CoM back over its support.

Choices the thesis leaves open (documented, configurable where it matters):

* epsilon, the kernel value at the cutoff, is not printed; :data:`DEFAULT_EPSILON` = 0.01, the value
  gym-jiminy uses for the same cutoff parameterization (``RBF_CUTOFF_ESP = 1e-2``).
* The centroidal-momentum value is taken literally from Table 4.2 as the scalar
  ``||h^p||^2 + ||h^omega||^2`` (the kernel then acts on its absolute value).
* Per-foot terms (contact forces, CoPs, orientations) are single rows of Table 4.2 with one weight per
  foot; their *weighted* value is ``w_L K_L + w_R K_R`` and their reported kernel value the mean
  ``(K_L + K_R) / 2``, so ``weighted = (w_L + w_R) * kernel`` like every other row (Fig. 4.3 says the
  contact-force row peaks at 8 = 4 per foot).
* "Double support" (DS) means both feet touch the ground; every other case (single support or
  flight) counts as SS, so the DS-only (steady-state) rows are then inactive and contribute 0.
* A foot that does not touch the ground has no CoP: its CoP kernel is 0.
* **Joint torques** (``torque_reading``). Read literally, the value is the norm over the 23
  controlled joints of tau_step (Eq. 4.1.11), and with the 10 Nm cutoff that kernel is at epsilon
  whenever the robot carries its weight: standing still at s_bar_0 (damped simulator) the norm is
  11.8 Nm, kernel 0.002, and it never rises. The thesis says its cutoffs were tuned so that every
  kernel is active, so the default reading is ``"rms"``: the norm divided by sqrt(23), the per-joint
  RMS torque (2.5 Nm standing, kernel 0.76, decreasing as the joints work harder). ``"norm"``
  keeps the literal reading.

>>> round(rbf_kernel([0.3, 0.4], [0.0, 0.0], cutoff=0.5), 6)    # ||x - x*|| = cutoff -> epsilon
0.01
>>> len(TABLE_4_2), sum(t.weight for t in TABLE_4_2 if t.weight > 0)
(12, 65.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from adherent_lite import lip
from adherent_lite.checks import as_array, as_scalar

DEFAULT_EPSILON = 0.01
"""Kernel value at the cutoff distance (Eq. 4.1.8); not printed in the thesis (see module notes)."""
SUPPORT_POLYGON_MARGIN = 0.025
"""Safety margin (m) by which the support polygon is shrunk for the CoM-projection term (§4.1.2)."""


@dataclass(frozen=True)
class RewardTerm:
    """One row of Table 4.2: ``weight`` (sum over both feet for per-foot rows), RBF ``cutoff``
    (None for boolean rows), and whether the row is active in single (``ss``) / double (``ds``) support."""

    name: str
    category: str  # "R" regularizer, "S" steady state, "T" transient
    unit: str
    weight: float
    cutoff: float | str | None  # a number, "mg/2" (half the nominal weight) or None (boolean row)
    ss: bool
    ds: bool
    per_foot: bool = False

    def resolved_cutoff(self, mass: float, gravity: float = lip.GRAVITY) -> float | None:
        """The cutoff in SI units (``"mg/2"`` evaluated for ``mass``)."""
        return 0.5 * mass * gravity if self.cutoff == "mg/2" else self.cutoff


def _table():
    return (
        RewardTerm("joint_torques", "R", "Nm", 5.0, 10.0, True, True),
        RewardTerm("joint_velocities", "R", "rad/s", 2.0, 1.0, True, True),
        RewardTerm("postural", "S", "rad", 10.0, 0.13, False, True),
        RewardTerm("com_projection", "S", "-", 10.0, None, False, True),
        RewardTerm("horizontal_com_velocity", "S", "m/s", 2.0, 0.5, False, True),
        RewardTerm("vertical_com_velocity", "T", "m/s", 2.0, 1.0, True, True),
        RewardTerm("centroidal_momentum", "T", "kg m^2/s", 1.0, 50.0, True, True),
        RewardTerm("feet_contact_forces", "T", "N", 8.0, "mg/2", True, True, per_foot=True),
        RewardTerm("feet_cops", "T", "m", 20.0, 0.3, True, True, per_foot=True),
        RewardTerm("feet_orientation", "T", "-", 3.0, 0.01, True, True, per_foot=True),
        RewardTerm("feet_in_contact", "T", "-", 2.0, None, True, True),
        RewardTerm("links_in_contact", "T", "-", -10.0, None, True, True),
    )


TABLE_4_2: tuple[RewardTerm, ...] = _table()
"""The 12 reward components of Table 4.2 (with the errata above fixed), in the table's order."""
TERM_NAMES: tuple[str, ...] = tuple(t.name for t in TABLE_4_2)


# --- kernels (Eqs. 4.1.5-4.1.8) ------------------------------------------------------------------
def rbf_bandwidth(cutoff, epsilon=DEFAULT_EPSILON) -> float:
    """Kernel bandwidth from the cutoff parameterization: ``gamma = -ln(epsilon) / x_c^2``.

    Thesis Eq. (4.1.7) with its sign erratum fixed (see the module notes). Raises ValueError unless
    ``cutoff > 0`` and ``0 < epsilon < 1``.

    >>> round(rbf_bandwidth(1.0, 0.01), 4)
    4.6052
    """
    cutoff = as_scalar(cutoff, "cutoff")
    epsilon = as_scalar(epsilon, "epsilon")
    if cutoff <= 0:
        raise ValueError(f"cutoff must be > 0; got {cutoff}")
    if not 0.0 < epsilon < 1.0:
        raise ValueError(f"epsilon must be in (0, 1); got {epsilon}")
    return float(-np.log(epsilon) / cutoff**2)


def rbf_kernel_of_distance(distance, cutoff, epsilon=DEFAULT_EPSILON):
    """``exp(-gamma d^2)`` element-wise for distances ``d = ||x - x*||`` (arrays allowed, e.g. for plots).

    >>> rbf_kernel_of_distance(np.array([0.0, 2.0]), cutoff=2.0).round(6).tolist()
    [1.0, 0.01]
    """
    d = np.asarray(distance, dtype=float)
    if not np.all(np.isfinite(d)):
        raise ValueError("distance must be finite; got NaN or inf")
    if np.any(d < 0):
        raise ValueError("distance must be >= 0 (it is a norm)")
    out = np.exp(-rbf_bandwidth(cutoff, epsilon) * d**2)
    return float(out) if out.ndim == 0 else out


def rbf_kernel(x, x_star, cutoff, epsilon=DEFAULT_EPSILON) -> float:
    """RBF kernel ``K(x, x*) = exp(-gamma ||x - x*||^2)`` of Eq. (4.1.5), gamma from Eq. (4.1.7) (fixed).

    ``x`` and ``x_star`` are scalars or vectors of the same shape (``x_star`` may be a scalar, e.g. a
    zero target); the result is in (0, 1], equal to 1 at ``x == x_star`` (Eq. 4.1.6) and to
    ``epsilon`` at distance ``cutoff`` (Eq. 4.1.8). Peer: ``gym_jiminy``'s ``radial_basis_function``.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    x_star = np.asarray(x_star, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be a scalar or a vector; got shape {x.shape}")
    if x_star.shape not in ((), (1,), x.shape):
        raise ValueError(f"x_star must be a scalar or have the shape of x {x.shape}; got {x_star.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(x_star))):
        raise ValueError("x and x_star must be finite; got NaN or inf")
    return rbf_kernel_of_distance(float(np.linalg.norm(x - x_star)), cutoff, epsilon)


# --- measurements and the total reward (Eq. 4.1.10) ---------------------------------------------
@dataclass
class RewardMeasurements:
    """Everything the Table 4.2 terms read at one agent step (SI units, inertial frame unless noted).

    ``joint_torques`` is tau_step of Eq. (4.1.11): the mean absolute PD torque of each controlled
    joint over the 40 physics steps. ``support_points`` are the ground contact points of both feet
    (K, 2 or 3). ``cop_*`` are the feet centres of pressure and ``foot_center_*`` the centres of the
    sole patches (the convex hull of each foot); ``foot_up_*`` is ``r_F^z . e3``, the z component of
    the sole frame's z axis. ``centroidal_momentum`` is ``[h^p; h^omega]`` in the mixed frame G-bar.
    """

    joint_torques: np.ndarray
    action: np.ndarray
    joint_positions: np.ndarray
    postural: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    centroidal_momentum: np.ndarray
    contact_left: bool
    contact_right: bool
    force_left: float
    force_right: float
    cop_left: np.ndarray
    cop_right: np.ndarray
    foot_center_left: np.ndarray
    foot_center_right: np.ndarray
    foot_up_left: float
    foot_up_right: float
    links_in_contact: bool
    support_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass
class RewardBreakdown:
    """Total reward of Eq. (4.1.10) with each term's kernel value and weighted value (0 when inactive)."""

    total: float
    weighted: dict[str, float]
    kernels: dict[str, float]
    double_support: bool
    com_in_support_polygon: bool
    support_polygon_center: np.ndarray | None


def convex_hull_2d(points) -> np.ndarray:
    """Vertices (counter-clockwise) of the convex hull of planar points (K, 2), Andrew's monotone chain.

    A dependency-free fast path for the few (<= ~16) contact points of two feet, checked in the tests
    against :class:`adherent_lite.lip.SupportPolygon` (scipy's Qhull), which costs ~0.4 ms per call
    here against ~20 us. Collinear points are dropped; degenerate sets return fewer than 3 vertices.

    >>> convex_hull_2d([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    """
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float)[:, :2].tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def chain(seq):
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 1e-15:
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(pts), chain(reversed(pts))
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def support_polygon_check(points, com_xy, margin=SUPPORT_POLYGON_MARGIN) -> tuple[bool, np.ndarray | None]:
    """Is ``com_xy`` at least ``margin`` inside the convex hull of ``points``? And the hull's centre.

    The support polygon is the convex hull of the feet contact points (§4.1.2), shrunk by ``margin``;
    its centre is the mean of the hull vertices. Degenerate contact sets (fewer than 3 non-collinear
    points) give ``(False, mean of the points)``; no points give ``(False, None)``.

    >>> support_polygon_check([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], [0.1, 0.1])
    (True, array([0.1, 0.1]))
    """
    com_xy = as_array(com_xy, (2,), "com_xy")
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return False, None
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or not np.all(np.isfinite(pts)):
        raise ValueError(f"points must be a finite array of shape (K, 2) or (K, 3); got shape {pts.shape}")
    hull = convex_hull_2d(pts)
    if len(hull) < 3:
        return False, pts[:, :2].mean(axis=0)
    edges = np.roll(hull, -1, axis=0) - hull
    rel = com_xy - hull
    depth = (edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / np.linalg.norm(edges, axis=1)
    return bool(depth.min() >= margin), hull.mean(axis=0)


_VECTOR_FIELDS = {"joint_torques": None, "action": None, "joint_positions": None, "postural": None,
                  "com_position": (3,), "com_velocity": (3,), "centroidal_momentum": (6,),
                  "foot_center_left": (3,), "foot_center_right": (3,)}


def check_measurements(m: RewardMeasurements) -> RewardMeasurements:
    """Validate a :class:`RewardMeasurements` (shapes, finiteness); returns it with float arrays."""
    if not isinstance(m, RewardMeasurements):
        raise TypeError(f"measurements must be a RewardMeasurements; got {type(m).__name__}")
    values = {}
    for name, shape in _VECTOR_FIELDS.items():
        try:
            arr = np.asarray(getattr(m, name), dtype=float)
        except (TypeError, ValueError) as err:
            raise TypeError(f"{name} must be a numeric array") from err
        if shape is None and arr.ndim != 1:
            raise ValueError(f"{name} must be a vector; got shape {arr.shape}")
        values[name] = as_array(arr, shape or arr.shape, name)
    if values["joint_positions"].shape != values["postural"].shape:
        raise ValueError(f"joint_positions {values['joint_positions'].shape} and postural "
                         f"{values['postural'].shape} must have the same shape")
    for name in ("force_left", "force_right", "foot_up_left", "foot_up_right"):
        values[name] = as_scalar(getattr(m, name), name)
    for name, touching in (("cop_left", m.contact_left), ("cop_right", m.contact_right)):
        cop = np.asarray(getattr(m, name), dtype=float)
        values[name] = as_array(cop, (3,), name) if touching else cop
    return dataclasses.replace(m, **values)


TORQUE_READINGS = ("rms", "norm")
"""Readings of the joint-torque value of Table 4.2: per-joint RMS (default) or the literal norm."""


def push_recovery_reward(m: RewardMeasurements, mass: float, gravity: float = lip.GRAVITY,
                         epsilon: float = DEFAULT_EPSILON, margin: float = SUPPORT_POLYGON_MARGIN,
                         validate: bool = True, torque_reading: str = "rms") -> RewardBreakdown:
    """Evaluate the 12 components of Table 4.2 and their weighted sum (thesis Eq. 4.1.10).

    ``mass`` is the robot's *nominal* mass (the contact-force target and cutoff are m g / 2).
    Terms not active in the current support phase contribute 0 (kernel and weighted value).
    ``validate=False`` skips input checks (the environment's hot path, whose inputs are known good).
    ``torque_reading``: ``"rms"`` (default) or ``"norm"`` (literal), see the module notes.
    """
    if torque_reading not in TORQUE_READINGS:
        raise ValueError(f"torque_reading must be one of {list(TORQUE_READINGS)}; got {torque_reading!r}")
    if validate:
        m = check_measurements(m)
        mass, gravity = as_scalar(mass, "mass"), as_scalar(gravity, "gravity")
        if mass <= 0 or gravity <= 0:
            raise ValueError(f"mass and gravity must be > 0; got {mass}, {gravity}")
        rbf_bandwidth(1.0, epsilon)  # validates epsilon
        as_scalar(margin, "margin")
    log_eps = np.log(epsilon)
    half_weight = 0.5 * mass * gravity
    ds = bool(m.contact_left and m.contact_right)
    com, v, h = m.com_position, m.com_velocity, m.centroidal_momentum
    inside, center = support_polygon_check(m.support_points, com[:2], margin) if ds else (False, None)

    def k(d2: float, cutoff: float) -> float:  # Eq. (4.1.5) with gamma of Eq. (4.1.7), fixed
        return float(np.exp(log_eps * d2 / cutoff**2))

    def sq(x) -> float:
        x = np.asarray(x, dtype=float)
        return float(x @ x) if x.ndim else float(x * x)

    values = {
        "joint_torques": lambda c: k(sq(m.joint_torques) / (len(m.joint_torques) if torque_reading == "rms" else 1), c),
        "joint_velocities": lambda c: k(sq(m.action), c),
        "postural": lambda c: k(sq(m.joint_positions - m.postural), c),
        "com_projection": lambda c: float(inside),
        "horizontal_com_velocity": lambda c: 0.0 if center is None else k(
            sq(v[:2] - lip.omega_from_height(max(com[2], 1e-3), gravity) * (center - com[:2])), c),
        "vertical_com_velocity": lambda c: k(v[2] ** 2, c),
        "centroidal_momentum": lambda c: k((h[:3] @ h[:3] + h[3:] @ h[3:]) ** 2, c),
        "feet_contact_forces": lambda c: 0.5 * (k((m.force_left - half_weight) ** 2, c)
                                                + k((m.force_right - half_weight) ** 2, c)),
        "feet_cops": lambda c: 0.5 * ((k(sq(m.cop_left - m.foot_center_left), c) if m.contact_left else 0.0)
                                      + (k(sq(m.cop_right - m.foot_center_right), c) if m.contact_right else 0.0)),
        "feet_orientation": lambda c: 0.5 * (k((m.foot_up_left - 1.0) ** 2, c) + k((m.foot_up_right - 1.0) ** 2, c)),
        "feet_in_contact": lambda c: float(ds),
        "links_in_contact": lambda c: float(bool(m.links_in_contact)),
    }
    kernels: dict[str, float] = {}
    weighted: dict[str, float] = {}
    for term in TABLE_4_2:
        active = term.ds if ds else term.ss
        kernels[term.name] = values[term.name](term.resolved_cutoff(mass, gravity)) if active else 0.0
        weighted[term.name] = term.weight * kernels[term.name]
    return RewardBreakdown(float(sum(weighted.values())), weighted, kernels, ds, inside, center)


def reward_table(mass: float, gravity: float = lip.GRAVITY) -> list[dict]:
    """Table 4.2 as rows of dicts (name, class, unit, weight, cutoff, SS, DS) with mg/2 filled in."""
    return [{"name": t.name, "class": t.category, "unit": t.unit, "weight": t.weight,
             "cutoff": t.resolved_cutoff(mass, gravity), "SS": t.ss, "DS": t.ds} for t in TABLE_4_2]
