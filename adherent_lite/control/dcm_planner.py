"""DCM trajectory planner for a footstep plan (thesis §6.1.1, Eqs. 6.1.1–6.1.3; Fig. 6.2).

Taught in ``book/03_lip_zmp_dcm.ipynb``.

Method (Romualdi et al. 2018, extending Englsberger et al. 2014):

1. **Single support, by a backward recursion.** Treat every support transfer as instantaneous, at a
   *virtual* instant T_j inside the double support that follows single support j (a fraction
   ``ds_split`` of it). On step j the ZMP sits on the stance foot, x_ZMP_j, and the DCM follows the
   solution of Eq. (1.3.25) for a constant ZMP,
   ξ_j(t) = x_ZMP_j + e^{ω (t − T_j)} (ξ_j^eos − x_ZMP_j)                       (Eq. 6.1.1)
   with the end-of-step DCM of the last step between the last two ZMPs,
   ξ_M^eos = α x_ZMP_{M+1} + (1 − α) x_ZMP_M                                      (Eq. 6.1.2)
   and ξ_{j−1}^eos = ξ_j(T_{j−1}) going backwards (instantaneous transitions ⇒ ξ^eos_{j−1} = ξ^ios_j).
2. **Double support, by cubic Hermite polynomials** (Eq. 6.1.3) that match the position and velocity
   of the neighbouring exponentials at the DS boundaries, so ξ is C¹ and the ZMP continuous.
3. **Boundary conditions** (thesis §6.1.1, last paragraph): the first DS starts from the measured
   ground CoM at rest (ξ = x_CoM, ξ̇ = 0) and the final DS ends, at rest, at the midpoint of the
   final feet.

The ZMP reference is x_ZMP = ξ − ξ̇/ω (Eq. 1.3.25) and the CoM is the exact solution of
ẋ = −ω (x − ξ) (Eq. 1.3.26) from the initial CoM: on each piece it is a particular solution
(polynomial or exponential) plus a decaying homogeneous term, so any sampling rate is exact.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_planar, as_positive, as_real, as_scalar, as_times
from adherent_lite.control.footsteps import ContactSchedule, contact_schedule
from adherent_lite.control.splines import cubic_hermite, eval_piecewise_cubic, piece_index
from adherent_lite.lip import GRAVITY, omega_from_height

__all__ = ["DCMPlan", "DCMTrajectory", "plan_dcm", "time_grid"]


@dataclass(frozen=True)
class DCMTrajectory:
    """Sampled DCM plan. Arrays: ``t`` (N,); ``dcm``, ``dcm_dot``, ``zmp``, ``com``, ``com_dot`` (N, 2);
    ``phase`` (N,) index into ``plan.schedule.phases``. ``plan`` re-samples at other times."""

    t: np.ndarray
    dcm: np.ndarray
    dcm_dot: np.ndarray
    zmp: np.ndarray
    com: np.ndarray
    com_dot: np.ndarray
    phase: np.ndarray
    omega: float
    plan: "DCMPlan" = field(repr=False)

    @property
    def single_support(self) -> np.ndarray:
        """(N,) True at samples in a single-support phase."""
        return self.phase % 2 == 1

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else float("nan")


def time_grid(t_start: float, t_end: float, dt) -> np.ndarray:
    """Uniform samples t_start, t_start + dt, ... up to t_end (included when it falls on the grid)."""
    dt = as_positive(dt, "dt")
    t_end = as_scalar(t_end, "t_end")
    if t_end <= t_start:
        raise ValueError(f"t_end must be later than the plan start {t_start:g}; got {t_end:g}")
    n = int(np.floor((t_end - t_start) / dt + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"dt = {dt:g} is longer than the plan ({t_end - t_start:g} s)")
    return t_start + dt * np.arange(n)


class DCMPlan:
    """The DCM plan of a footstep list, as analytic pieces that :meth:`sample` evaluates at any times.

    Parameters: ``steps`` (a footstep list, see :func:`~adherent_lite.control.footsteps.contact_schedule`),
    ``com_height`` [m] (ω = √(g/h)), ``initial_com`` (2,) the measured ground-projected CoM (default
    the midpoint of the initial feet), ``alpha_last`` α of Eq. (6.1.2) (0.5 ends the last single
    support at the midpoint of the final feet), ``ds_split`` the fraction of each double support at
    which the virtual instantaneous transition of the single-support recursion sits,
    ``final_ds_duration`` [s] the length of the final double support (default: that of the double
    support before the last step).

    Attributes for plots (thesis Fig. 6.2): ``ss_zmp``, ``ss_ios``, ``ss_eos`` (M, 2) per single
    support step; ``virtual_times`` (M,) the T_j; ``ds_boundaries`` (M + 1, 2, 2) the DCM at the
    start and end of every double support; ``t_start``, ``t_end`` (end of the final DS).
    """

    def __init__(self, steps, com_height, *, initial_com=None, alpha_last=0.5, ds_split=0.5,
                 final_ds_duration=None, gravity=GRAVITY):
        schedule: ContactSchedule = contact_schedule(steps)
        self.schedule = schedule
        self.omega = w = omega_from_height(com_height, gravity)
        self.alpha_last = alpha = as_real(alpha_last, "alpha_last", low=0, high=1)
        self.ds_split = beta = as_real(ds_split, "ds_split", low=0, high=1)
        phases = schedule.phases
        ds, ss = phases[0::2], phases[1::2]
        M = len(ss)
        if final_ds_duration is None:
            final_ds_duration = ds[M - 1].duration
        self.final_ds_duration = t_final = as_positive(final_ds_duration, "final_ds_duration")

        start_mid, final_mid = schedule.midpoint(ds[0]), schedule.midpoint(ds[M])
        if initial_com is None:
            x0 = start_mid
        else:
            x0 = as_planar(initial_com, "initial_com")
        self.initial_dcm, self.final_dcm = x0.copy(), final_mid

        steps_ = schedule.steps
        zmp = np.array([steps_[p.contacts[0]].xy for p in ss])  # stance foot of each SS
        (landing,) = set(ds[M].contacts) - set(ss[M - 1].contacts)
        ds_durations = np.array([p.duration for p in ds[:M]] + [t_final])
        T = np.array([ss[j].t_end + beta * ds_durations[j + 1] for j in range(M)])  # virtual ends T_j
        T_before_first = ds[0].t_start + beta * ds_durations[0]
        eos = np.empty((M, 2))
        ios = np.empty((M, 2))
        eos[M - 1] = alpha * steps_[landing].xy + (1.0 - alpha) * zmp[M - 1]  # Eq. (6.1.2)
        for j in range(M - 1, -1, -1):  # backward recursion of Eq. (6.1.1)
            t_prev = T[j - 1] if j > 0 else T_before_first
            ios[j] = zmp[j] + np.exp(w * (t_prev - T[j])) * (eos[j] - zmp[j])
            if j > 0:
                eos[j - 1] = ios[j]
        self.ss_zmp, self.ss_ios, self.ss_eos, self.virtual_times = zmp, ios, eos, T

        def exp_state(j: int, t: float) -> tuple[np.ndarray, np.ndarray]:
            e = np.exp(w * (t - T[j])) * (eos[j] - zmp[j])
            return zmp[j] + e, w * e

        # Pieces: DS0, SS1, DS1, ..., SS_M, DS_M, then a constant tail at the final midpoint.
        starts, poly, exp_coef, exp_time, ds_bounds = [], [], [], [], []
        zero = np.zeros(2)
        for k, ph in enumerate(phases):
            if ph.kind == "SS":
                j = k // 2
                starts.append(ph.t_start)
                poly.append(np.stack([zmp[j], zero, zero, zero]))
                exp_coef.append(eos[j] - zmp[j])
                exp_time.append(T[j])
                continue
            j = k // 2  # DS index
            p0, v0 = (x0, zero) if j == 0 else exp_state(j - 1, ph.t_start)
            if j < M:
                t1 = ph.t_end
                p1, v1 = exp_state(j, t1)
            else:
                t1 = ph.t_start + t_final
                p1, v1 = final_mid, zero
            starts.append(ph.t_start)
            poly.append(cubic_hermite(p0, v0, p1, v1, t1 - ph.t_start))  # Eq. (6.1.3)
            exp_coef.append(zero)
            exp_time.append(np.inf)
            ds_bounds.append((p0, p1))
        self.t_start, self.t_end = phases[0].t_start, ss[-1].t_end + t_final
        starts.append(self.t_end)
        poly.append(np.stack([final_mid, zero, zero, zero]))
        exp_coef.append(zero)
        exp_time.append(np.inf)
        self.ds_boundaries = np.array(ds_bounds)
        self._starts = np.array(starts)
        self._poly = np.array(poly)
        self._exp_coef = np.array(exp_coef)
        self._exp_time = np.array(exp_time)
        self._n_phases = len(phases)

        # CoM (Eq. 1.3.26): particular solution P of P + P'/ω = ξ on each piece, plus e^{−ωτ} (x_a − P(a)).
        c = self._poly
        self._com_poly = np.stack([
            c[:, 0] - c[:, 1] / w + 2 * c[:, 2] / w**2 - 6 * c[:, 3] / w**3,
            c[:, 1] - 2 * c[:, 2] / w + 6 * c[:, 3] / w**2,
            c[:, 2] - 3 * c[:, 3] / w,
            c[:, 3],
        ], axis=1)
        self._com_start = np.empty((len(starts), 2))
        self._com_start[0] = x0
        for k in range(len(starts) - 1):
            self._com_start[k + 1] = self._pieces_at(np.array([k]), self._starts[k + 1 : k + 2])[2][0]

    def _pieces_at(self, k: np.ndarray, t: np.ndarray):
        """DCM, its velocity and the CoM at times ``t`` on pieces ``k`` (CoM needs ``_com_start[k]``)."""
        w = self.omega
        _, (xi, xi_dot) = eval_piecewise_cubic(self._starts, self._poly, t, derivatives=1, piece=k)
        _, (P,) = eval_piecewise_cubic(self._starts, self._com_poly, t, derivatives=0, piece=k)
        exp_term = self._exp_coef[k] * np.exp(w * (t - self._exp_time[k]))[:, None]
        P_a = self._com_poly[k, 0] + 0.5 * self._exp_coef[k] * np.exp(w * (self._starts[k] - self._exp_time[k]))[:, None]
        com = P + 0.5 * exp_term + np.exp(-w * (t - self._starts[k]))[:, None] * (self._com_start[k] - P_a)
        return xi + exp_term, xi_dot + w * exp_term, com

    def sample(self, t) -> DCMTrajectory:
        """Evaluate the plan at times ``t`` (1D, finite, >= ``t_start``; after ``t_end`` it stays at rest)."""
        t = as_times(t)
        if np.min(t) < self.t_start:
            raise ValueError(f"t must be >= the plan start {self.t_start:g}; got {np.min(t):g}")
        w = self.omega
        k = piece_index(self._starts, t)
        xi, xi_dot, com = self._pieces_at(k, t)
        return DCMTrajectory(
            t=t,
            dcm=xi,
            dcm_dot=xi_dot,
            zmp=xi - xi_dot / w,  # Eq. (1.3.25)
            com=com,
            com_dot=-w * (com - xi),  # Eq. (1.3.26)
            phase=np.minimum(k, self._n_phases - 1),
            omega=w,
            plan=self,
        )


def plan_dcm(steps, com_height, dt, *, t_end=None, initial_com=None, alpha_last=0.5, ds_split=0.5,
             final_ds_duration=None, gravity=GRAVITY) -> DCMTrajectory:
    """Plan the DCM for a footstep list and sample it every ``dt`` seconds (thesis §6.1.1).

    Samples run from the plan start to ``t_end`` (default: the end of the final double support,
    where the DCM comes to rest at the midpoint of the final feet). Keyword arguments are those of
    :class:`DCMPlan`. Returns a :class:`DCMTrajectory` with ``t``, ``dcm``, ``dcm_dot``, ``zmp``
    (= ξ − ξ̇/ω), ``com`` (Eq. 1.3.26 integrated exactly), ``com_dot`` and ``phase``.

    >>> from adherent_lite.control import Footstep
    >>> steps = [Footstep("left", (0.0, 0.08), t_on=0.0, t_off=1.6),
    ...          Footstep("right", (0.0, -0.08), t_on=0.0, t_off=0.8),
    ...          Footstep("right", (0.2, -0.08), t_on=1.2),
    ...          Footstep("left", (0.2, 0.08), t_on=2.0)]
    >>> traj = plan_dcm(steps, com_height=0.53, dt=0.01)
    >>> float(traj.t[-1]), traj.dcm[-1].round(6), traj.com[0]
    (2.4, array([0.2, 0. ]), array([0., 0.]))
    """
    plan = DCMPlan(steps, com_height, initial_com=initial_com, alpha_last=alpha_last, ds_split=ds_split,
                   final_ds_duration=final_ds_duration, gravity=gravity)
    return plan.sample(time_grid(plan.t_start, plan.t_end if t_end is None else t_end, dt))

