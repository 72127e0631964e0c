"""Rigid-body transforms, velocities and forces (thesis §1.1 and the Notation section).

Taught in ``book/01_rigid_bodies.ipynb``.

Conventions (``docs/architecture.md`` §3): ``H`` is a 4×4 homogeneous transform ᴬH_B (frame B seen from frame A),
``R`` a rotation ᴬR_B, 6D velocities are ordered ``[linear; angular]`` and wrenches
``[force; torque]``.

A 6D velocity of frame B relative to frame A has three common coordinate representations, named
here as in the rest of the package:

``"left"``
    left-trivialized or *body* velocity ᴮv_{A,B}, coordinates in B (Eqs. 1.1.19–1.1.21);
``"right"``
    right-trivialized or *inertial* velocity ᴬv_{A,B}, coordinates in A (Eqs. 1.1.23–1.1.25);
``"mixed"``
    ᴮ⁽ᴬ⁾v_{A,B} = [ᴬȯ_B; ᴬω_{A,B}], coordinates in the mixed frame B[A] = (o_B, [A])
    (Eqs. 1.1.35–1.1.37). This is the representation used for the system velocity (Eq. 1.2.16).

A wrench given in "left"/"right"/"mixed" representation has its coordinates in the same frame
(B, A or B[A]) as the velocity of that name, so ``v @ f`` is the same power in every
representation.

Peer equivalents: pinocchio ``pin.skew``, ``pin.exp3``/``pin.log3``, ``pin.exp6``/``pin.log6``,
``SE3.action`` (= ᴬX_B), ``SE3.dualAction`` (= ᴬX_B^{-T}), ``SE3.act(pin.Motion)`` /
``SE3.act(pin.Force)``, and the reference frames ``pin.LOCAL`` / ``pin.WORLD`` /
``pin.LOCAL_WORLD_ALIGNED`` (= "left" / "right" / "mixed"). Modern Robotics calls the velocity
transform ``Adjoint`` and the exponential ``MatrixExp6``.

>>> H = exp_se3([1.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
>>> np.allclose(log_se3(H), [1.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
True
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array, as_scalar

ROTATION_TOL = 1e-6
"""Default tolerance on RᵀR = I (and on the last row of H) used by the validators."""

DERIVATIVE_TOL = 1e-6
"""Default tolerance on the skew-symmetry of RᵀṘ used to validate Ḣ (Eqs. 1.1.13–1.1.16)."""

REPRESENTATIONS = ("left", "right", "mixed")
"""Names of the 6D velocity / wrench representations (left = body, right = inertial, mixed)."""

__all__ = [
    "ROTATION_TOL", "DERIVATIVE_TOL", "REPRESENTATIONS",
    "as_rotation", "as_transform", "as_transform_derivative",
    "hat", "vee", "exp_so3", "log_so3", "exp_se3", "log_se3", "rodrigues",
    "transform", "transform_points", "inverse_transform", "mixed_frame_transform",
    "velocity_transform", "force_transform",
    "velocity_representation_transform", "wrench_representation_transform",
    "convert_velocity", "convert_wrench",
    "left_trivialized_velocity", "right_trivialized_velocity", "mixed_velocity",
    "transform_derivative", "point_velocity",
]

_POINTS = [(3,), ("N", 3)]  # one point or N of them
_SERIES_THRESHOLD = 1e-2  # below this rotation angle, use Taylor series for the SE(3) coefficients


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------


def _check_representation(representation, name: str) -> str:
    if not isinstance(representation, str) or representation not in REPRESENTATIONS:
        raise ValueError(
            f"{name} must be one of 'left' (body), 'right' (inertial) or 'mixed'; got {representation!r}"
        )
    return representation


def as_rotation(R, name: str = "R", tol: float = ROTATION_TOL) -> np.ndarray:
    """Validate and return a rotation matrix (3×3, RᵀR = I within ``tol``, det = +1).

    The set SO(3) of the Notation section. Raises ValueError (naming ``name``) otherwise.

    >>> as_rotation(np.diag([1.0, -1.0, 1.0]))
    Traceback (most recent call last):
    ...
    ValueError: R must be a rotation matrix (R^T R = I within 1e-06, det = +1); got det = -1.0
    """
    R = as_array(R, (3, 3), name)
    orth_err = np.max(np.abs(R.T @ R - np.eye(3)))
    det = float(np.linalg.det(R))
    if orth_err > tol or det <= 0:
        raise ValueError(
            f"{name} must be a rotation matrix (R^T R = I within {tol:g}, det = +1); "
            f"got det = {float(f'{det:.6g}')}" + (f", max |R^T R - I| = {orth_err:.3g}" if orth_err > tol else "")
        )
    return R


def as_transform(H, name: str = "H", tol: float = ROTATION_TOL) -> np.ndarray:
    """Validate and return a homogeneous transform (4×4, rotation block, last row [0 0 0 1]).

    The set SE(3) of the Notation section, in the form of Eq. (1.1.5).

    >>> as_transform(np.zeros((4, 4)))
    Traceback (most recent call last):
    ...
    ValueError: H must be a homogeneous transform with last row [0, 0, 0, 1]; got [0. 0. 0. 0.]
    """
    H = as_array(H, (4, 4), name)
    if np.max(np.abs(H[3] - np.array([0.0, 0.0, 0.0, 1.0]))) > tol:
        raise ValueError(f"{name} must be a homogeneous transform with last row [0, 0, 0, 1]; got {H[3]}")
    as_rotation(H[:3, :3], name=f"{name}[:3, :3]", tol=tol)
    return H


def as_transform_derivative(H_dot, H, name: str = "H_dot", tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Validate and return Ḣ, the time derivative of the transform ``H`` (Eq. 1.1.8).

    Checks the shape (4×4), finiteness, a zero last row and that Ḣ is tangent to SE(3) at ``H``:
    ``S = RᵀṘ`` must be skew-symmetric (Eqs. 1.1.14, 1.1.16), i.e. ``max|S + Sᵀ| <= tol·max(1, max|S|)``.
    ``H`` itself is validated with :func:`as_transform`.

    >>> as_transform_derivative(np.diag([1.0, 0.0, 0.0, 0.0]), np.eye(4))
    Traceback (most recent call last):
    ...
    ValueError: H_dot must be tangent to SE(3) at H: R^T R_dot must be skew-symmetric within 1e-06; got max |S + S^T| = 2
    """
    H = as_transform(H)
    H_dot = as_array(H_dot, (4, 4), name)
    scale = max(1.0, float(np.max(np.abs(H_dot))))
    if np.max(np.abs(H_dot[3])) > tol * scale:
        raise ValueError(f"{name} must have a zero last row (derivative of [0, 0, 0, 1]); got {H_dot[3]}")
    S = H[:3, :3].T @ H_dot[:3, :3]
    sym_err = float(np.max(np.abs(S + S.T)))
    if sym_err > tol * max(1.0, float(np.max(np.abs(S)))):
        raise ValueError(
            f"{name} must be tangent to SE(3) at H: R^T R_dot must be skew-symmetric within {tol:g}; "
            f"got max |S + S^T| = {sym_err:.3g}"
        )
    return H_dot


# --------------------------------------------------------------------------------------------
# hat / vee, exponential and logarithm maps
# --------------------------------------------------------------------------------------------


def hat(x) -> np.ndarray:
    """The (·)^∧ operator of the Notation section.

    A 3-vector ω maps to the skew matrix ω^∧ ∈ so(3) with ω^∧ b = ω × b; a 6-vector [v; ω] maps
    to the 4×4 se(3) matrix [[ω^∧, v], [0, 0]] (Eqs. 1.1.21, 1.1.25). Peer: ``pin.skew`` (3-vectors).

    >>> hat([1.0, 2.0, 3.0]) @ np.array([0.0, 0.0, 1.0])
    array([ 2., -1.,  0.])
    """
    x = as_array(x, [(3,), (6,)], "x", what="a 3-vector or a 6-vector [v; omega]")
    if x.shape == (3,):
        return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])
    out = np.zeros((4, 4))
    out[:3, :3] = hat(x[3:])
    out[:3, 3] = x[:3]
    return out


def vee(X, tol: float = 1e-9) -> np.ndarray:
    """Inverse of :func:`hat`: a 3×3 skew matrix → 3-vector, a 4×4 se(3) matrix → [v; ω].

    Raises ValueError when the input is not skew-symmetric (resp. not in se(3)) within ``tol``
    relative to its largest entry (at least 1).

    >>> vee(hat([1.0, 2.0, 3.0]))
    array([1., 2., 3.])
    """
    X = as_array(X, [(3, 3), (4, 4)], "X", what="a 3x3 or 4x4 matrix")
    scale = max(1.0, float(np.max(np.abs(X))))
    if X.shape == (3, 3):
        if np.max(np.abs(X + X.T)) > tol * scale:
            raise ValueError("vee expects a skew-symmetric 3x3 matrix (X = -X^T)")
        return np.array([X[2, 1], X[0, 2], X[1, 0]])
    if np.max(np.abs(X[3])) > tol * scale:
        raise ValueError("vee expects an se(3) matrix whose last row is zero")
    return np.concatenate([X[:3, 3], vee(X[:3, :3], tol)])


def _so3_coefficients(theta: float) -> tuple[float, float]:
    """sin(θ)/θ and (1 − cos θ)/θ², written with sinc so that both are exact at θ = 0."""
    return float(np.sinc(theta / np.pi)), 0.5 * float(np.sinc(theta / (2.0 * np.pi))) ** 2


def exp_so3(omega) -> np.ndarray:
    """Exponential map so(3) → SO(3): the rotation by |ω| about ω/|ω|.

    exp(ω^∧) = I + sin θ/θ ω^∧ + (1 − cos θ)/θ² (ω^∧)², θ = |ω|, i.e. the (corrected) Rodrigues
    formula of Eq. (1.2.5) written for a rotation vector; exact at θ = 0. Peer: ``pin.exp3``.

    >>> np.round(exp_so3([0.0, 0.0, np.pi / 2]) @ [1.0, 0.0, 0.0], 12)
    array([0., 1., 0.])
    """
    omega = as_array(omega, (3,), "omega")
    a, b = _so3_coefficients(float(np.linalg.norm(omega)))
    W = hat(omega)
    return np.eye(3) + a * W + b * (W @ W)


def log_so3(R) -> np.ndarray:
    """Logarithm SO(3) → so(3): the rotation vector ω (|ω| ≤ π) with exp_so3(ω) = R.

    The angle is θ = atan2(|s|, (tr R − 1)/2) with s = vee((R − Rᵀ)/2) = sin θ · axis, accurate
    at every angle. Away from π the vector is θ s / sin θ; near π (where s carries no precision)
    the axis comes from the symmetric part (R + Rᵀ)/2 − cos θ I = (1 − cos θ) a aᵀ and its sign
    from s. At θ = π exactly, ω and −ω are both valid; either may be returned.
    Raises ValueError if ``R`` is not a rotation. Peer: ``pin.log3``.

    >>> np.round(log_so3(exp_so3([0.1, -0.2, 0.3])), 12)
    array([ 0.1, -0.2,  0.3])
    """
    R = as_rotation(R)
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (np.trace(R) - 1.0)
    theta = float(np.arctan2(np.linalg.norm(s), c))
    if c > -0.5:  # θ < 2π/3: sin θ is well away from 0 unless θ is, where sinc is exact
        return s / np.sinc(theta / np.pi)
    S = 0.5 * (R + R.T) - c * np.eye(3)  # = (1 − cos θ) a aᵀ with 1 − cos θ >= 1.5
    k = int(np.argmax(np.diag(S)))
    axis = S[:, k] / np.linalg.norm(S[:, k])
    if axis @ s < 0.0:
        axis = -axis
    return theta * axis


def exp_se3(xi) -> np.ndarray:
    """Exponential map se(3) → SE(3) of a twist ξ = [v; ω] (linear first, as in Eq. 1.1.20).

    exp(ξ^∧) = [[exp_so3(ω), V v], [0, 1]] with V = I + (1 − cos θ)/θ² ω^∧ + (θ − sin θ)/θ³ (ω^∧)².
    ``exp_se3(t * xi) @ H0`` is the motion with constant right-trivialized velocity ξ, and
    ``H0 @ exp_se3(t * xi)`` the one with constant left-trivialized velocity ξ.
    Peer: ``pin.exp6`` (Modern Robotics ``MatrixExp6``).

    >>> exp_se3([1.0, 2.0, 3.0, 0.0, 0.0, 0.0])[:3, 3]
    array([1., 2., 3.])
    """
    xi = as_array(xi, (6,), "xi")
    v, omega = xi[:3], xi[3:]
    theta = float(np.linalg.norm(omega))
    a, b = _so3_coefficients(theta)
    if theta < _SERIES_THRESHOLD:
        c = 1.0 / 6.0 - theta**2 / 120.0 + theta**4 / 5040.0
    else:
        c = (theta - np.sin(theta)) / theta**3
    W = hat(omega)
    W2 = W @ W
    H = np.eye(4)
    H[:3, :3] = np.eye(3) + a * W + b * W2
    H[:3, 3] = (np.eye(3) + b * W + c * W2) @ v
    return H


def log_se3(H) -> np.ndarray:
    """Logarithm SE(3) → se(3): the twist ξ = [v; ω] (|ω| ≤ π) with exp_se3(ξ) = H.

    ω = log_so3(R), v = V⁻¹ p with V⁻¹ = I − ω^∧/2 + (1 − (θ/2) cot(θ/2))/θ² (ω^∧)², which stays
    finite up to θ = π. Raises ValueError if ``H`` is not a homogeneous transform. Peer: ``pin.log6``.

    >>> log_se3(np.eye(4))
    array([0., 0., 0., 0., 0., 0.])
    """
    H = as_transform(H)
    omega = log_so3(H[:3, :3])
    theta = float(np.linalg.norm(omega))
    if theta < _SERIES_THRESHOLD:
        d = 1.0 / 12.0 + theta**2 / 720.0 + theta**4 / 30240.0
    else:
        half = 0.5 * theta
        d = (1.0 - half * np.cos(half) / np.sin(half)) / theta**2
    W = hat(omega)
    v = (np.eye(3) - 0.5 * W + d * (W @ W)) @ H[:3, 3]
    return np.concatenate([v, omega])


_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_rotation(axis: str, angle) -> np.ndarray:
    """Elementary rotation(s) about a coordinate axis: R_x, R_y or R_z, for a scalar or an array of angles.

    Returns shape ``np.shape(angle) + (3, 3)``; equals ``exp_so3(angle * e_axis)`` (Eq. 1.2.5 corrected)
    for each angle. Peer: scipy ``Rotation.from_euler(axis, angle)``.

    >>> np.allclose(axis_rotation("z", np.pi / 2) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    True
    >>> axis_rotation("y", np.zeros(4)).shape
    (4, 3, 3)
    """
    if axis not in _AXIS_INDEX:
        raise ValueError(f"axis must be 'x', 'y' or 'z'; got {axis!r}")
    angle = as_array(angle, (...,), "angle")
    i = _AXIS_INDEX[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    R[..., i, i] = 1.0
    R[..., j, j], R[..., j, k], R[..., k, j], R[..., k, k] = c, -s, s, c
    return R


def rodrigues(axis, angle, tol: float = ROTATION_TOL) -> np.ndarray:
    """Rotation by ``angle`` (rad) about the unit vector ``axis``: I + sin s a^∧ + (1 − cos s) (a^∧)².

    The joint rotation of a revolute joint, thesis Eq. (1.2.5) **corrected**: the thesis prints
    I + cos(s) a^∧ + sin(s) (a^∧)², which swaps sin and cos (at s = 0 it is not even the identity,
    and in general it is not orthogonal; see book chapter 01's Erratum cell). ``axis`` must have
    unit norm within ``tol``; a zero or non-unit axis raises ValueError rather than being
    normalized silently. Equals ``exp_so3(angle * axis)``; peer: ``pin.exp3(angle * axis)``.

    >>> np.round(rodrigues([0.0, 0.0, 1.0], np.pi / 2), 12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    axis = as_array(axis, (3,), "axis")
    angle = as_scalar(angle, "angle")
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > tol:
        raise ValueError(f"axis must be a unit vector (|axis| = 1 within {tol:g}); got |axis| = {norm:.6g}")
    A = hat(axis)
    return np.eye(3) + np.sin(angle) * A + (1.0 - np.cos(angle)) * (A @ A)


# --------------------------------------------------------------------------------------------
# transforms
# --------------------------------------------------------------------------------------------


def transform(R, p) -> np.ndarray:
    """Build ᴬH_B from ᴬR_B and ᴬo_B (Eq. 1.1.5). Peer: ``pin.SE3(R, p).homogeneous``.

    >>> transform(np.eye(3), [1.0, 2.0, 3.0])[:3, 3]
    array([1., 2., 3.])
    """
    H = np.eye(4)
    H[:3, :3] = as_rotation(R)
    H[:3, 3] = as_array(p, (3,), "p")
    return H


def transform_points(H, points) -> np.ndarray:
    """Map point coordinates ᴮp to ᴬp = ᴬR_B ᴮp + ᴬo_B (Eqs. 1.1.4–1.1.6).

    ``points`` is a 3-vector or an (N, 3) array; the result has the same shape.
    Peer: ``pin.SE3.act`` on a 3-vector.

    >>> transform_points(transform(np.eye(3), [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    array([1., 1., 0.])
    """
    H = as_transform(H)
    return as_array(points, _POINTS, "points") @ H[:3, :3].T + H[:3, 3]


def inverse_transform(H) -> np.ndarray:
    """ᴮH_A = ᴬH_B⁻¹ = [[Rᵀ, −Rᵀo], [0, 1]] without a general matrix inverse (Eq. 1.1.7).

    Peer: ``pin.SE3.inverse()``.

    >>> H = transform(exp_so3([0.3, 0.0, 0.0]), [1.0, 2.0, 3.0])
    >>> np.allclose(inverse_transform(H) @ H, np.eye(4))
    True
    """
    H = as_transform(H)
    R, o = H[:3, :3], H[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ o
    return out


def mixed_frame_transform(H) -> np.ndarray:
    """ᴮ⁽ᴬ⁾H_B = [[ᴬR_B, 0], [0, 1]] for H = ᴬH_B (Eq. 1.1.36).

    B[A] = (o_B, [A]) is the mixed frame of thesis Fig. 1.1: the origin of B with the orientation
    of A. ``velocity_transform(mixed_frame_transform(H))`` is ᴮ⁽ᴬ⁾X_B, which maps left-trivialized
    (body) velocities to mixed ones (Eq. 1.1.37); see also :func:`velocity_representation_transform`.
    Peer: ``pin.SE3(R, np.zeros(3))``.

    >>> mixed_frame_transform(transform(np.eye(3), [1.0, 2.0, 3.0]))[:3, 3]
    array([0., 0., 0.])
    """
    H = as_transform(H)
    out = np.eye(4)
    out[:3, :3] = H[:3, :3]
    return out


def velocity_transform(H) -> np.ndarray:
    """ᴬX_B = [[R, o^∧ R], [0, R]] for H = ᴬH_B (Eq. 1.1.33), mapping ᴮv ↦ ᴬv (Eq. 1.1.34).

    Equivalently (ᴬX_B ᴮv)^∧ = ᴬH_B ᴮv^∧ ᴬH_B⁻¹ (Eqs. 1.1.27–1.1.28). Composition:
    X(H₁H₂) = X(H₁)X(H₂), X(H⁻¹) = X(H)⁻¹. Peer: ``pin.SE3(R, o).action`` (Modern Robotics ``Adjoint``).

    >>> velocity_transform(np.eye(4)).shape
    (6, 6)
    """
    H = as_transform(H)
    R, o = H[:3, :3], H[:3, 3]
    X = np.zeros((6, 6))
    X[:3, :3] = R
    X[:3, 3:] = hat(o) @ R
    X[3:, 3:] = R
    return X


def force_transform(H) -> np.ndarray:
    """ₐX^B = ᴬX_B^{−T} = ᴮX_Aᵀ = [[R, 0], [o^∧ R, R]] for H = ᴬH_B, mapping _B f ↦ _A f (Eq. 1.1.39).

    Erratum Eq. (1.1.40): the thesis labels this matrix ᴬX_Bᵀ; the printed matrix is right, but it
    equals the inverse transpose ᴬX_B^{−T}, not the transpose. Power is invariant:
    (ᴬX_B ᴮv)ᵀ (ₐX^B _B f) = ᴮvᵀ _B f. Peer: ``pin.SE3(R, o).dualAction``.

    >>> H = transform(exp_so3([0.1, 0.2, 0.3]), [1.0, -2.0, 0.5])
    >>> np.allclose(force_transform(H), np.linalg.inv(velocity_transform(H)).T)
    True
    """
    H = as_transform(H)
    R, o = H[:3, :3], H[:3, 3]
    X = np.zeros((6, 6))
    X[:3, :3] = R
    X[3:, :3] = hat(o) @ R
    X[3:, 3:] = R
    return X


def _representation_frame(H: np.ndarray, representation: str) -> np.ndarray:
    """ᴬH_F of the frame F whose coordinates a representation uses: B, A or B[A]."""
    if representation == "left":
        return H
    out = np.eye(4)
    if representation == "mixed":
        out[:3, 3] = H[:3, 3]
    return out


def _representation_change(H, from_: str, to: str) -> np.ndarray:
    """ᴳH_F between the frames F and G in which the ``from_`` and ``to`` representations express things."""
    H = as_transform(H)
    F = _representation_frame(H, _check_representation(from_, "from_"))
    G = _representation_frame(H, _check_representation(to, "to"))
    return inverse_transform(G) @ F


def velocity_representation_transform(H, from_: str = "left", to: str = "mixed") -> np.ndarray:
    """6×6 matrix T with v_to = T v_from for the velocity of B relative to A, H = ᴬH_B.

    ``from_`` / ``to`` are "left" (body, coordinates in B), "right" (inertial, in A) or "mixed"
    (in B[A]). T = ᴳX_F for the frames F, G of the two representations (Eq. 1.1.34):
    left→right is ᴬX_B (Eq. 1.1.28), left→mixed is ᴮ⁽ᴬ⁾X_B = blockdiag(R, R) (Eq. 1.1.37),
    mixed→right is [[I, o^∧], [0, I]] (Eq. 1.1.26).
    Peer: pinocchio ``pin.LOCAL`` / ``pin.WORLD`` / ``pin.LOCAL_WORLD_ALIGNED``.

    >>> H = transform(exp_so3([0.0, 0.0, 0.5]), [1.0, 2.0, 3.0])
    >>> T = velocity_representation_transform(H, from_="left", to="mixed")
    >>> np.allclose(T[:3, 3:], 0.0) and np.allclose(T[:3, :3], H[:3, :3])
    True
    """
    return velocity_transform(_representation_change(H, from_, to))


def wrench_representation_transform(H, from_: str = "left", to: str = "mixed") -> np.ndarray:
    """6×6 matrix with f_to = T f_from for a wrench [force; torque], H = ᴬH_B.

    The dual of :func:`velocity_representation_transform`: T = (ᴳX_F)^{−T} (Eqs. 1.1.39–1.1.40,
    with the Eq. 1.1.40 erratum). left→mixed gives the mixed force representation
    _{B[A]}f = blockdiag(R, R) _B f of Eq. (1.1.41). Peer: ``pin.SE3.dualAction``.

    >>> H = transform(exp_so3([0.0, 0.0, 0.5]), [1.0, 2.0, 3.0])
    >>> T = wrench_representation_transform(H, from_="left", to="mixed")
    >>> np.allclose(T, np.kron(np.eye(2), H[:3, :3]))
    True
    """
    return force_transform(_representation_change(H, from_, to))


def convert_velocity(H, v, from_: str = "left", to: str = "mixed") -> np.ndarray:
    """Re-express the 6D velocity ``v`` = [linear; angular] of B relative to A, H = ᴬH_B.

    Representations "left" (body, Eq. 1.1.20), "right" (inertial, Eq. 1.1.24), "mixed"
    (Eq. 1.1.37); see :func:`velocity_representation_transform`. Peer: ``SE3.act(pin.Motion(v))``.

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> convert_velocity(H, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0], from_="mixed", to="right")
    array([ 0., -1.,  0.,  0.,  0.,  1.])
    """
    v = as_array(v, (6,), "v")
    return velocity_representation_transform(H, from_, to) @ v


def convert_wrench(H, f, from_: str = "left", to: str = "mixed") -> np.ndarray:
    """Re-express the wrench ``f`` = [force; torque] between the frames B ("left"), A ("right")
    and B[A] ("mixed") of H = ᴬH_B (Eqs. 1.1.39–1.1.41).

    ``convert_velocity(H, v, a, b) @ convert_wrench(H, f, a, b) == v @ f`` (power invariance).
    Peer: ``SE3.act(pin.Force(f))``.

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> convert_wrench(H, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], from_="mixed", to="right")
    array([0., 1., 0., 0., 0., 1.])
    """
    f = as_array(f, (6,), "f")
    return wrench_representation_transform(H, from_, to) @ f


# --------------------------------------------------------------------------------------------
# velocities from (H, Ḣ)
# --------------------------------------------------------------------------------------------


def _skew_vee(S: np.ndarray) -> np.ndarray:
    """vee of the skew part of an (already validated, nearly skew) 3×3 matrix."""
    return vee(0.5 * (S - S.T))


def left_trivialized_velocity(H, H_dot, tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Body velocity ᴮv_{A,B} = (ᴬH_B⁻¹ ᴬḢ_B)^∨ = [Rᵀȯ; (RᵀṘ)^∨] (Eqs. 1.1.18–1.1.21).

    Representation "left". ``H_dot`` is validated by :func:`as_transform_derivative` with ``tol``.
    Peer: pinocchio ``pin.LOCAL`` velocities.

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> left_trivialized_velocity(H, hat([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) @ H)
    array([0., 1., 0., 0., 0., 1.])
    """
    H_dot = as_transform_derivative(H_dot, H, tol=tol)
    R = np.asarray(H, dtype=float)[:3, :3]
    return np.concatenate([R.T @ H_dot[:3, 3], _skew_vee(R.T @ H_dot[:3, :3])])


def right_trivialized_velocity(H, H_dot, tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Inertial velocity ᴬv_{A,B} = (ᴬḢ_B ᴬH_B⁻¹)^∨ = [ȯ − ṘRᵀo; (ṘRᵀ)^∨] (Eqs. 1.1.22–1.1.25).

    Representation "right". Its linear part ȯ + o × ω (Eq. 1.1.26) is the velocity of the body
    point currently passing through the origin of A, not ȯ. ``H_dot`` is validated by
    :func:`as_transform_derivative`. Peer: pinocchio ``pin.WORLD`` velocities.

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> right_trivialized_velocity(H, hat([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) @ H)
    array([0., 0., 0., 0., 0., 1.])
    """
    H_dot = as_transform_derivative(H_dot, H, tol=tol)
    H = np.asarray(H, dtype=float)
    R, o = H[:3, :3], H[:3, 3]
    W = H_dot[:3, :3] @ R.T
    return np.concatenate([H_dot[:3, 3] - W @ o, _skew_vee(W)])


def mixed_velocity(H, H_dot, tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Mixed velocity ᴮ⁽ᴬ⁾v_{A,B} = [ᴬȯ_B; (ṘRᵀ)^∨] = ᴮ⁽ᴬ⁾X_B ᴮv_{A,B} (Eqs. 1.1.35–1.1.37).

    Representation "mixed": the linear part is the plain time derivative of the position and the
    angular part is the inertial angular velocity. ``H_dot`` is validated by
    :func:`as_transform_derivative`. Peer: pinocchio ``pin.LOCAL_WORLD_ALIGNED`` velocities.

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> mixed_velocity(H, hat([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) @ H)
    array([0., 1., 0., 0., 0., 1.])
    """
    H_dot = as_transform_derivative(H_dot, H, tol=tol)
    R = np.asarray(H, dtype=float)[:3, :3]
    return np.concatenate([H_dot[:3, 3], _skew_vee(H_dot[:3, :3] @ R.T)])


def transform_derivative(H, v, representation: str = "mixed") -> np.ndarray:
    """Ḣ of H = ᴬH_B moving with the 6D velocity ``v`` given in ``representation``.

    The inverse of the three trivializations: Ḣ = H v^∧ ("left", Eq. 1.1.21), Ḣ = v^∧ H ("right",
    Eq. 1.1.25), and [[ω^∧R, ȯ], [0, 0]] for v = [ȯ; ω] ("mixed", Eqs. 1.1.17, 1.1.37).

    >>> transform_derivative(np.eye(4), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])[:3, 3]
    array([1., 0., 0.])
    """
    H = as_transform(H)
    v = as_array(v, (6,), "v")
    representation = _check_representation(representation, "representation")
    if representation == "left":
        return H @ hat(v)
    if representation == "right":
        return hat(v) @ H
    H_dot = np.zeros((4, 4))
    H_dot[:3, :3] = hat(v[3:]) @ H[:3, :3]
    H_dot[:3, 3] = v[:3]
    return H_dot


def point_velocity(H, H_dot, points, tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Velocity ᴬṗ of the body points that currently sit at ``points`` (coordinates in A).

    Differentiating Eq. (1.1.6) for a body-fixed ᴮp gives ᴬṗ̃ = Ḣ H⁻¹ ᴬp̃ = ᴬv^∧ ᴬp̃, i.e.
    ᴬṗ = ᴬv + ᴬω × ᴬp with ᴬv the right-trivialized linear velocity (Eq. 1.1.25). At ᴬp = 0 this is
    ᴬv itself; at ᴬp = ᴬo_B it is ȯ, the mixed linear velocity. ``points``: (3,) or (N, 3).

    >>> H = transform(np.eye(3), [1.0, 0.0, 0.0])
    >>> point_velocity(H, hat([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) @ H, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    array([[0., 0., 0.],
           [0., 1., 0.]])
    """
    v = right_trivialized_velocity(H, H_dot, tol=tol)
    return v[:3] + np.cross(v[3:], as_array(points, _POINTS, "points"))
