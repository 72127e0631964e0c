"""Swing-foot trajectories between consecutive contacts of each foot (thesis §6.1.1, Eqs. 6.1.4–6.1.6).

Taught in ``book/03_lip_zmp_dcm.ipynb``.

During a swing from contact c (lift-off at t₀ = c.t_off) to the next contact c' of the same foot
(touch-down at t_N = c'.t_on), with apex time t_apex = t₀ + ``apex_ratio`` (t_N − t₀):

* **Position** (Eq. 6.1.4): two cubic pieces, [t₀, t_apex] and [t_apex, t_N], each fixed by its
  boundary positions and velocities. Vertically the foot rises from the ground at rest to ``height``
  at the apex with zero vertical velocity and comes back down at rest. Horizontally the
  minimum-acceleration path with zero end velocities is the single cubic p₀ + (p_N − p₀) s(τ); the
  two pieces reproduce it by matching its position and velocity at the apex.
* **Orientation** (Eq. 6.1.5): R(t) = exp(s(t − t₀) log(R_N R₀ᵀ)) R₀. For flat-ground footsteps the
  rotations are about z, log(R_N R₀ᵀ) = Δψ e₃ with Δψ the wrapped yaw change, so
  R(t) = R_z(ψ₀ + s Δψ) and ω = ṡ Δψ e₃.
* **Time law, erratum Eq. (6.1.6).** The thesis prints s(τ) = 3τ²/T² − 3τ³/T³, which gives
  s(T) = 0: the foot would rotate back to its *initial* orientation. The law with zero end velocities
  and s(0) = 0, s(T) = 1 is s(τ) = 3τ²/T² − 2τ³/T³ (:func:`time_law`).

While a foot is in contact its pose is the contact's and its velocity zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_positive, as_real, as_times
from adherent_lite.control.footsteps import FEET, contact_schedule
from adherent_lite.control.splines import cubic_hermite, eval_piecewise_cubic

__all__ = ["time_law", "FootTrajectory", "plan_swing_feet"]


def time_law(tau, duration) -> tuple[np.ndarray, np.ndarray]:
    """s(τ) = 3τ²/T² − 2τ³/T³ and ṡ(τ) (corrected Eq. 6.1.6), τ clipped to [0, T].

    >>> s, s_dot = time_law([0.0, 0.5, 1.0], 1.0)
    >>> s.tolist(), s_dot.tolist()
    ([0.0, 0.5, 1.0], [0.0, 1.5, 0.0])
    """
    T = as_positive(duration, "duration")
    r = np.clip(as_array(tau, (...,), "tau") / T, 0.0, 1.0)
    return 3 * r**2 - 2 * r**3, (6 * r - 6 * r**2) / T


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True)
class FootTrajectory:
    """A foot's reference on times ``t`` (N,): ``position``, ``velocity``, ``acceleration`` (N, 3) of the
    sole frame (mixed/inertial velocities), ``yaw``, ``yaw_rate`` (N,), ``in_contact`` (N,) bool."""

    foot: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    in_contact: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        """ᴵR_F (N, 3, 3) = R_z(yaw) (Eq. 6.1.5 for rotations about z)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        R = np.zeros((len(self.yaw), 3, 3))
        R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
        return R

    @property
    def angular_velocity(self) -> np.ndarray:
        """ᴵω_{I,F} (N, 3) = ṡ Δψ e₃."""
        out = np.zeros((len(self.yaw), 3))
        out[:, 2] = self.yaw_rate
        return out


def plan_swing_feet(steps, t, *, height=0.025, apex_ratio=0.4) -> dict[str, FootTrajectory]:
    """Reference poses of both feet for a footstep plan, sampled at times ``t`` (e.g. ``traj.t``).

    ``height`` [m] is the apex clearance above the ground, ``apex_ratio`` in (0, 1) the apex time
    as a fraction of each swing (ADHERENT: 0.025 m at 0.4). Returns ``{"left": ..., "right": ...}``.

    >>> from adherent_lite.control import Footstep
    >>> steps = [Footstep("left", (0.0, 0.08), t_on=0.0, t_off=1.6),
    ...          Footstep("right", (0.0, -0.08), t_on=0.0, t_off=0.8),
    ...          Footstep("right", (0.2, -0.08), t_on=1.2),
    ...          Footstep("left", (0.2, 0.08), t_on=2.0)]
    >>> feet = plan_swing_feet(steps, [0.8, 0.96, 1.2])
    >>> feet["right"].position.round(4).tolist()
    [[0.0, -0.08, 0.0], [0.0704, -0.08, 0.025], [0.2, -0.08, 0.0]]
    """
    schedule = contact_schedule(steps)
    h = as_positive(height, "height", allow_zero=True)
    r = as_real(apex_ratio, "apex_ratio", low=0, high=1, low_open=True, high_open=True)
    t = as_times(t)

    out = {}
    for foot in FEET:
        contacts = [schedule.steps[i] for i in schedule.foot_contacts(foot)]
        starts, coeffs, contact_piece = [], [], []
        unwrapped = contacts[0].yaw
        zero = np.zeros(4)
        for a, b in zip(contacts, contacts[1:] + [None]):
            pa = np.array([*a.position, 0.0, unwrapped])  # channels x, y, z, yaw
            starts.append(a.t_on)
            coeffs.append(np.stack([pa, zero, zero, zero]))
            contact_piece.append(True)
            if b is None:
                break
            dpsi = _wrap(b.yaw - a.yaw)  # log(R_N R_0^T) = dpsi e3
            pb = np.array([*b.position, 0.0, unwrapped + dpsi])
            T = b.t_on - a.t_off
            s, s_dot = time_law(r * T, T)
            p_apex = pa + (pb - pa) * s
            v_apex = (pb - pa) * s_dot
            p_apex[2], v_apex[2] = h, 0.0
            starts += [a.t_off, a.t_off + r * T]
            coeffs += [cubic_hermite(pa, zero, p_apex, v_apex, r * T),
                       cubic_hermite(p_apex, v_apex, pb, zero, (1 - r) * T)]
            contact_piece += [False, False]
            unwrapped += dpsi
        k, (p, v, acc) = eval_piecewise_cubic(np.array(starts), np.array(coeffs), t, derivatives=2)
        out[foot] = FootTrajectory(
            foot=foot, t=t, position=p[:, :3], velocity=v[:, :3], acceleration=acc[:, :3],
            yaw=p[:, 3], yaw_rate=v[:, 3], in_contact=np.array(contact_piece)[k],
        )
    return out
