"""Floating-base conventions shared by the from-scratch tree and the fast path (thesis §1.2).

Taught in ``book/02_multibody.ipynb``.

System-velocity representations ("mixed", Eq. 1.2.16; "left", Eq. 1.2.15) and the map between
their base parts (Eq. 1.1.37), the checks of configurations, names and contact wrenches, the
centroidal rate of change of Eq. (1.2.36), configuration steps with a constant system velocity and
the finite-difference Jacobian oracle. :class:`adherent_lite.multibody.KinematicTree` and
:class:`adherent_lite.kinematics.Kinematics` both build on them (``adherent_lite.multibody``
re-exports every name).
"""

from __future__ import annotations

import difflib

import numpy as np

from adherent_lite import checks, rigid

__all__ = ["SYSTEM_REPRESENTATIONS", "check_system_representation", "lookup", "check_configuration",
           "check_wrenches", "base_velocity_map", "base_to_representation", "centroidal_rate",
           "integrate_configuration", "numerical_jacobian"]

SYSTEM_REPRESENTATIONS = ("mixed", "left")
"""System-velocity representations accepted by the Jacobian and momentum functions."""


# --------------------------------------------------------------------------------------------
# validation helpers shared by the from-scratch tree and the fast path (adherent_lite.kinematics)
# --------------------------------------------------------------------------------------------


def check_system_representation(representation) -> str:
    """Return ``representation`` if it is a system-velocity representation ("mixed" or "left")."""
    if not isinstance(representation, str) or representation not in SYSTEM_REPRESENTATIONS:
        raise ValueError(
            "representation must be 'mixed' (nu = [d/dt p_B; omega_B inertial; s_dot], Eq. 1.2.16) or "
            f"'left' (nu = [B v; B omega; s_dot], Eq. 1.2.15); got {representation!r}"
        )
    return representation


def lookup(name, index: dict[str, int], kind: str) -> int:
    """``index[name]``; TypeError for a non-string, ValueError naming close matches for an unknown name."""
    if not isinstance(name, str):
        raise TypeError(f"{kind} name must be a string; got {type(name).__name__}")
    try:
        return index[name]
    except KeyError:
        close = difflib.get_close_matches(name, list(index), n=4, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"unknown {kind} {name!r}{hint}") from None


def check_configuration(H_base, s, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate q = (ᴵH_B, s) of Eq. (1.2.13)."""
    return rigid.as_transform(H_base, "H_base"), checks.as_array(s, (n_joints,), "s")


def check_wrenches(contact_frames, wrenches) -> tuple[tuple[str, ...], np.ndarray]:
    """Validate contact frame names (a sequence, not a string) and one [force; torque] row per frame."""
    if isinstance(contact_frames, str):
        raise TypeError("contact_frames must be a sequence of frame names (e.g. ['l_sole', 'r_sole']), not a string")
    contact_frames = tuple(contact_frames)
    wrenches = checks.as_array(wrenches, (len(contact_frames), 6), "wrenches")
    return contact_frames, wrenches


def base_velocity_map(H_base) -> np.ndarray:
    """ᴮX_{B[I]} = blockdiag(ᴵR_Bᵀ, ᴵR_Bᵀ) (Eq. 1.1.37), with ᴮν_base = ᴮX_{B[I]} ν_base (Eqs. 1.2.15-1.2.16).

    Equals ``rigid.velocity_representation_transform(H_base, "mixed", "left")``, built without checks
    (the fast path calls it once per configuration).
    """
    T = np.zeros((6, 6))
    T[:3, :3] = T[3:, 3:] = H_base[:3, :3].T
    return T


def base_to_representation(J: np.ndarray, H_base: np.ndarray, representation: str) -> np.ndarray:
    """Right-multiply a matrix acting on the left system velocity ᴮν by blockdiag(ᴮX_{B[I]}, I_n).

    The result acts on the system velocity of ``representation`` (Eq. 1.2.24a, right factor; see
    :func:`base_velocity_map`): only the six base columns change. ``J`` may be a stack
    (..., rows, 6 + n); it is not modified.
    """
    if representation == "left":
        return J
    out = J.copy()
    out[..., :6] = J[..., :6] @ base_velocity_map(H_base)
    return out


def centroidal_rate(H_contacts, x_com, wrenches, mass: float, gravity, representation: str) -> np.ndarray:
    """ᴳ̄ḣ = Σ_k ᴳ̄X^{C_k} f_k + m ḡ (Eq. 1.2.36) for contact poses ᴵH_{C_k} and wrenches f_k.

    ``representation`` "mixed" means f_k = _{C_k[I]}f (force and torque about o_{C_k}, world axes,
    Eq. 1.1.41); "left" means f_k = _{C_k}f (coordinates in C_k, as printed in Eq. 1.2.36b).
    """
    rate = np.zeros(6)
    rate[:3] = mass * np.asarray(gravity)
    for H_C, f in zip(H_contacts, wrenches):
        H_G_C = H_C.copy() if representation == "left" else np.eye(4)
        H_G_C[:3, 3] = H_C[:3, 3] - x_com  # ᴳ̄H_C (or ᴳ̄H_{C[I]}): Ḡ is at x_CoM with the axes of I
        rate += rigid.force_transform(H_G_C) @ f
    return rate


# --------------------------------------------------------------------------------------------
# configuration steps and the finite-difference oracle
# --------------------------------------------------------------------------------------------


def integrate_configuration(H_base, s, nu, dt: float, representation: str = "mixed") -> tuple[np.ndarray, np.ndarray]:
    """Move q = (ᴵH_B, s) for ``dt`` seconds with the constant system velocity ``nu`` (Eq. 1.2.13 ↦ q(dt)).

    ``"left"``: ᴵH_B exp(dt ᴮv^∧) (constant body twist, pinocchio's ``pin.integrate`` on the free
    flyer); ``"mixed"``: ᴵp_B + dt ᴵȯ_B and exp(dt ω^∧) ᴵR_B (constant inertial linear and angular
    velocity, Eq. 1.2.16). Joints move additively, s + dt ṡ.

    >>> H, s = integrate_configuration(np.eye(4), np.zeros(2), [1, 0, 0, 0, 0, 0, 0.5, 0], 2.0)
    >>> H[:3, 3], s
    (array([2., 0., 0.]), array([1., 0.]))
    """
    representation = check_system_representation(representation)
    H_base = rigid.as_transform(H_base, "H_base")
    s = checks.as_array(s, np.shape(s), "s")
    nu = checks.as_array(nu, (6 + s.size,), "nu")
    dt = checks.as_scalar(dt, "dt")
    if representation == "left":
        H = H_base @ rigid.exp_se3(dt * nu[:6])
    else:
        H = rigid.transform(rigid.exp_so3(dt * nu[3:6]) @ H_base[:3, :3], H_base[:3, 3] + dt * nu[:3])
    return H, s + dt * nu[6:]


def numerical_jacobian(forward_kinematics, H_base, s, representation: str = "mixed", eps: float = 1e-6) -> np.ndarray:
    """Central finite-difference Jacobian of ``forward_kinematics(H_base, s) -> ᴵH_F`` (6, 6 + n).

    The independent oracle for Eqs. (1.2.22)-(1.2.24): column j steps q by ±eps along the j-th unit
    system velocity of ``representation`` (:func:`integrate_configuration`) and returns the frame
    velocity of the central difference Ḣ_F, left-trivialized (``rigid.left_trivialized_velocity``) or
    mixed (``rigid.mixed_velocity``). Truncation error O(eps²), round-off ~1e-16/eps.
    """
    representation = check_system_representation(representation)
    H_base = rigid.as_transform(H_base, "H_base")
    s = checks.as_array(s, np.shape(s), "s")
    H_F = forward_kinematics(H_base, s)
    velocity = rigid.left_trivialized_velocity if representation == "left" else rigid.mixed_velocity
    J = np.zeros((6, 6 + s.size))
    for j in range(6 + s.size):
        e = np.zeros(6 + s.size)
        e[j] = 1.0
        H_plus = forward_kinematics(*integrate_configuration(H_base, s, e, eps, representation))
        H_minus = forward_kinematics(*integrate_configuration(H_base, s, e, -eps, representation))
        J[:, j] = velocity(H_F, (H_plus - H_minus) / (2 * eps))
    return J
