"""Instantaneous simplified-model controllers of thesis §6.1.2: the DCM controller and the ZMP-CoM controller.

Taught in ``book/03_lip_zmp_dcm.ipynb``.

Both are small stateful objects: construct with the LIP ω and the control period ``dt``, call
:meth:`reset` when (re)starting, then :meth:`step` once per control cycle. Gains are scalars (same
on x and y) or per-axis pairs.

**DCM instantaneous controller** (Eq. 6.1.7)::

    x*_ZMP = ξ_ref − ξ̇_ref/ω + K_p (ξ − ξ_ref) + K_i ∫ (ξ − ξ_ref) dt

On the LIP (Eq. 1.3.25) the error e = ξ − ξ_ref obeys ė = ω (1 − K_p) e − ω K_i ∫e (Eq. 6.1.8):
stable iff K_p > 1 and K_i ≥ 0 per axis (the thesis asks K_i > 0; with K_i = 0 the error still
decays as e^{−ω (K_p − 1) t}, the integral just stops mattering). Sampled at ``dt`` with the ZMP held
over each period, the exact closed loop is e_{k+1} = M e_k (:meth:`DCMController.sampled_closed_loop`),
which also bounds K_p from above (K_p < coth(ω dt / 2) when K_i = 0). ``check_gains=True`` enforces
both; pass ``check_gains=False`` to build a violating controller on purpose (e.g. to watch it diverge).

**ZMP-CoM controller** (Eq. 6.1.9, Choi et al. 2006)::

    ẋ*_LIP = ẋ_ref − K_ZMP (x_ZMP_ref − x_ZMP) + K_CoM (x_ref − x_LIP)

The commanded CoM velocity is for a velocity/position-controlled robot; the commanded CoM position
is its Euler integral (thesis §6.2), kept in :attr:`ZMPCoMController.com_cmd`. With the robot's CoM
following the command and the measured ZMP obeying the LIP, x_ZMP = x − ẍ/ω², the CoM error obeys
(K_ZMP/ω²) ë + ė + (K_CoM − K_ZMP) e = 0, which is stable **iff 0 < K_ZMP < K_CoM**; this is what
``check_gains`` enforces. The thesis states K_CoM > ω and 0 < K_ZMP < ω, a *sufficient* condition:
ADHERENT's defaults (K_CoM = 4, K_ZMP = 1) break K_CoM > ω for iCub (ω ≈ 4.3 at 0.53 m) and are
still stable (shown in ``book/03_lip_zmp_dcm.ipynb``). :meth:`ZMPCoMController.thesis_conditions_hold`
reports the printed condition.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_gain, as_planar, as_positive

__all__ = ["DCMController", "ZMPCoMController"]


class DCMController:
    """DCM instantaneous controller (thesis Eq. 6.1.7): DCM error → desired ZMP.

    ``omega`` the LIP ω [1/s]; ``dt`` the control period [s] (for the integral); ``kp`` K_p^ξ
    (default 1.1, ADHERENT's k_dcm); ``ki`` K_i^ξ [1/s] (default 0). Gains are scalars or (x, y) pairs.

    >>> ctrl = DCMController(omega=4.3, dt=0.01)
    >>> ctrl.step(dcm=[0.01, 0.0], dcm_ref=[0.0, 0.0], dcm_dot_ref=[0.0, 0.0]).round(6)
    array([0.011, 0.   ])
    >>> DCMController(omega=4.3, dt=0.01, kp=0.9)
    Traceback (most recent call last):
    ...
    ValueError: kp must exceed 1 on each axis for the DCM error to decay (Eq. 6.1.8); got [0.9 0.9]. Pass check_gains=False to build it anyway.
    """

    def __init__(self, omega, dt, *, kp=1.1, ki=0.0, check_gains=True):
        self.omega = as_positive(omega, "omega")
        self.dt = as_positive(dt, "dt")
        self.kp = as_gain(kp, "kp")
        self.ki = as_gain(ki, "ki")
        if check_gains:
            if np.any(self.kp <= 1.0):
                raise ValueError(
                    f"kp must exceed 1 on each axis for the DCM error to decay (Eq. 6.1.8); got {self.kp}. "
                    "Pass check_gains=False to build it anyway."
                )
            if np.any(self.ki < 0.0):
                raise ValueError(f"ki must be >= 0 on each axis (Eq. 6.1.8); got {self.ki}. Pass check_gains=False to build it anyway.")
            radius = self.sampled_spectral_radius()
            if np.any(radius >= 1.0):
                raise ValueError(
                    f"gains kp={self.kp}, ki={self.ki} are too high for dt={self.dt:g} s: the sampled loop has "
                    f"spectral radius {radius} >= 1 (see sampled_closed_loop). Pass check_gains=False to build it anyway."
                )
        self.reset()

    def reset(self) -> None:
        """Zero the integral of the DCM error."""
        self.integral = np.zeros(2)

    def sampled_closed_loop(self, axis: int = 0) -> np.ndarray:
        """Exact sampled closed loop on the LIP for one axis: [e_{k+1}; I_k] = M [e_k; I_{k−1}].

        With ξ_{k+1} = a ξ_k − (a − 1) x_ZMP,k, a = e^{ω dt} (Eq. 1.3.25 with the ZMP held over dt) and
        the integral updated before use, I_k = I_{k−1} + dt e_k.
        """
        a = np.exp(self.omega * self.dt)
        kp, ki, dt = self.kp[axis], self.ki[axis], self.dt
        return np.array([[a - (a - 1) * (kp + ki * dt), -(a - 1) * ki], [dt, 1.0]])

    def sampled_spectral_radius(self) -> np.ndarray:
        """(2,) spectral radius of the sampled closed loop per axis (the integrator mode is ignored when K_i = 0)."""
        out = np.empty(2)
        for axis in range(2):
            M = self.sampled_closed_loop(axis)
            out[axis] = abs(M[0, 0]) if self.ki[axis] == 0 else np.max(np.abs(np.linalg.eigvals(M)))
        return out

    def step(self, dcm, dcm_ref, dcm_dot_ref) -> np.ndarray:
        """Desired ZMP (2,) from the measured DCM and the reference DCM and DCM velocity (Eq. 6.1.7)."""
        xi = as_planar(dcm, "dcm")
        xi_ref = as_planar(dcm_ref, "dcm_ref")
        xi_dot_ref = as_planar(dcm_dot_ref, "dcm_dot_ref")
        error = xi - xi_ref
        self.integral = self.integral + self.dt * error
        return xi_ref - xi_dot_ref / self.omega + self.kp * error + self.ki * self.integral


class ZMPCoMController:
    """ZMP-CoM controller (thesis Eq. 6.1.9): desired ZMP and CoM reference → commanded CoM velocity.

    ``omega`` the LIP ω [1/s]; ``dt`` the control period [s] (Euler integration of the command into
    :attr:`com_cmd`); ``k_com`` K_CoM [1/s] (default 4.0) and ``k_zmp`` K_ZMP [1/s] (default 1.0),
    ADHERENT's values. Gains are scalars or (x, y) pairs.

    >>> ctrl = ZMPCoMController(omega=4.3, dt=0.01)
    >>> ctrl.step(com=[0.0, 0.0], zmp=[0.01, 0.0], com_ref=[0.0, 0.0], com_dot_ref=[0.1, 0.0],
    ...           zmp_ref=[0.0, 0.0]).round(6)
    array([0.11, 0.  ])
    """

    def __init__(self, omega, dt, *, k_com=4.0, k_zmp=1.0, check_gains=True):
        self.omega = as_positive(omega, "omega")
        self.dt = as_positive(dt, "dt")
        self.k_com = as_gain(k_com, "k_com")
        self.k_zmp = as_gain(k_zmp, "k_zmp")
        if check_gains and (np.any(self.k_zmp <= 0) or np.any(self.k_com <= self.k_zmp)):
            raise ValueError(
                f"the ZMP-CoM loop (Eq. 6.1.9) is stable iff 0 < k_zmp < k_com on each axis; got k_com={self.k_com}, "
                f"k_zmp={self.k_zmp}. Pass check_gains=False to build it anyway."
            )
        self.reset()

    def thesis_conditions_hold(self) -> bool:
        """Whether the thesis' sufficient condition K_CoM > ω and 0 < K_ZMP < ω holds on both axes."""
        return bool(np.all(self.k_com > self.omega) and np.all((self.k_zmp > 0) & (self.k_zmp < self.omega)))

    def reset(self, com=None) -> None:
        """Restart the Euler integral of the command (:attr:`com_cmd`) from ``com`` (default: set on the first step)."""
        self.com_cmd = None if com is None else as_planar(com, "com").copy()

    def step(self, com, zmp, com_ref, com_dot_ref, zmp_ref) -> np.ndarray:
        """Commanded CoM velocity (2,) from the measured CoM and ZMP and the references (Eq. 6.1.9).

        Also advances :attr:`com_cmd` ← com_cmd + dt · ẋ* (starting from the first measured CoM).
        """
        u = self.command(com=com, zmp=zmp, com_ref=com_ref, com_dot_ref=com_dot_ref, zmp_ref=zmp_ref)
        start = as_planar(com, "com") if self.com_cmd is None else self.com_cmd
        self.com_cmd = start + self.dt * u
        return u

    def command(self, com, zmp, com_ref, com_dot_ref, zmp_ref) -> np.ndarray:
        """Eq. (6.1.9) without touching the controller state (affine in ``zmp`` with slope ``k_zmp``)."""
        x = as_planar(com, "com")
        p = as_planar(zmp, "zmp")
        x_ref = as_planar(com_ref, "com_ref")
        x_dot_ref = as_planar(com_dot_ref, "com_dot_ref")
        p_ref = as_planar(zmp_ref, "zmp_ref")
        return x_dot_ref - self.k_zmp * (p_ref - p) + self.k_com * (x_ref - x)
