"""Closed-loop simulation of a LIP robot tracking a DCM plan with the §6.1.2 controllers.

Taught in ``book/03_lip_zmp_dcm.ipynb``.

The plant is the LIP of Eq. (1.3.5), stepped exactly with the ZMP held over each control period
(:func:`adherent_lite.lip.lip_step`). How the ZMP arises depends on which controllers are given:

* **no controller** — open loop: the planned ZMP ``traj.zmp`` is applied;
* **DCM controller only** — the robot realizes the desired ZMP of Eq. (6.1.7) (ideal ZMP tracking,
  e.g. a torque-controlled ankle); this is the loop whose error obeys Eq. (6.1.8);
* **with the ZMP-CoM controller** — the robot is velocity-controlled like iCub under the whole-body
  QP: its CoM velocity at the end of each period equals the command of Eq. (6.1.9), and the ZMP is
  whatever the LIP needs for that (x_ZMP = x − ẍ/ω², solved exactly over the period). The
  controller reads the ZMP of the same period (the F/T-measured ZMP of a continuous-time loop);
  since Eq. (6.1.9) is affine in the measured ZMP this is solved in closed form. The desired ZMP
  comes from the DCM controller when one is given, else from the plan.

Disturbances: ``zmp_disturbance`` d is the difference between the true ZMP acting on the LIP and
the ZMP the controllers rely on (the commanded one, or the measured one with the ZMP-CoM
controller): a foot-model or sensor error. ``pushes`` are CoM velocity kicks (t, Δẋ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_planar, as_scalar
from adherent_lite.control.controllers import DCMController, ZMPCoMController
from adherent_lite.control.dcm_planner import DCMTrajectory
from adherent_lite.lip import lip_step

__all__ = ["LIPTrackingResult", "simulate_lip_tracking"]


@dataclass(frozen=True)
class LIPTrackingResult:
    """Simulated LIP on the plan's times ``t`` (N,): ``com``, ``com_dot``, ``dcm`` at each t_k and the true
    ``zmp`` applied on [t_k, t_k + dt) (N, 2); ``zmp_cmd`` the desired ZMP (plan or Eq. 6.1.7) and
    ``com_dot_cmd`` the Eq. (6.1.9) command (None without a ZMP-CoM controller)."""

    t: np.ndarray
    com: np.ndarray
    com_dot: np.ndarray
    dcm: np.ndarray
    zmp: np.ndarray
    zmp_cmd: np.ndarray
    com_dot_cmd: np.ndarray | None
    dcm_error: np.ndarray


def simulate_lip_tracking(traj: DCMTrajectory, *, dcm_controller: DCMController | None = None,
                          zmp_com_controller: ZMPCoMController | None = None, pushes=(),
                          zmp_disturbance=None, initial_com=None, initial_com_dot=None) -> LIPTrackingResult:
    """Simulate the LIP tracking ``traj`` (see the module docstring for the three set-ups).

    Controllers must run at the plan's sample time ``traj.dt`` and are :meth:`reset` here. The plant
    uses ``traj.omega``; a controller built with another ω models a height mismatch. ``pushes`` is a
    sequence of (time, (Δẋ, Δẏ)) applied at the first sample at or after ``time``. The initial state
    defaults to the plan's (``traj.com[0]``, ``traj.com_dot[0]``).
    """
    if not isinstance(traj, DCMTrajectory):
        raise TypeError(f"traj must be a DCMTrajectory (from plan_dcm); got {type(traj).__name__}")
    n, dt, w = len(traj.t), traj.dt, traj.omega
    for name, ctrl, cls in (("dcm_controller", dcm_controller, DCMController),
                            ("zmp_com_controller", zmp_com_controller, ZMPCoMController)):
        if ctrl is None:
            continue
        if not isinstance(ctrl, cls):
            raise TypeError(f"{name} must be a {cls.__name__}; got {type(ctrl).__name__}")
        if abs(ctrl.dt - dt) > 1e-9:
            raise ValueError(f"{name}.dt = {ctrl.dt:g} differs from the plan sample time {dt:g}")
    if zmp_disturbance is None:
        disturbance = np.zeros((n, 2))
    else:
        disturbance = np.broadcast_to(as_array(zmp_disturbance, [(2,), (n, 2)], "zmp_disturbance"), (n, 2))
    kicks = np.zeros((n, 2))
    for i, item in enumerate(pushes):
        try:
            t_push, dv = item
        except (TypeError, ValueError) as err:
            raise ValueError(f"pushes must be (time, (dvx, dvy)) pairs; got {item!r}") from err
        t_push = as_scalar(t_push, f"pushes[{i}] time")
        dv = as_planar(dv, f"pushes[{i}] velocity change")
        k = int(np.searchsorted(traj.t, t_push - 1e-9))
        if k >= n:
            raise ValueError(f"push time {t_push:g} is after the end of the plan ({traj.t[-1]:g})")
        kicks[k] += dv

    x = traj.com[0].copy() if initial_com is None else as_planar(initial_com, "initial_com")
    v = traj.com_dot[0].copy() if initial_com_dot is None else as_planar(initial_com_dot, "initial_com_dot")
    com, com_dot, zmp, zmp_cmd = (np.empty((n, 2)) for _ in range(4))
    com_dot_cmd = np.empty((n, 2)) if zmp_com_controller is not None else None
    if dcm_controller is not None:
        dcm_controller.reset()
    if zmp_com_controller is not None:
        zmp_com_controller.reset(x)
    ch, sh = np.cosh(w * dt), np.sinh(w * dt)
    for k in range(n):
        v = v + kicks[k]
        com[k], com_dot[k] = x, v
        xi = x + v / w
        if dcm_controller is None:
            p_des = traj.zmp[k]
        else:
            p_des = dcm_controller.step(dcm=xi, dcm_ref=traj.dcm[k], dcm_dot_ref=traj.dcm_dot[k])
        zmp_cmd[k] = p_des
        if zmp_com_controller is None:
            p_true = p_des + disturbance[k]
        else:
            refs = dict(com=x, com_ref=traj.com[k], com_dot_ref=traj.com_dot[k], zmp_ref=p_des)
            # Velocity-controlled robot: v_{k+1} = u_k needs p_true = x + (ch v - u)/(w sh); the controller
            # reads p_meas = p_true - d and u = c + k_zmp p_meas (Eq. 6.1.9 is affine in the ZMP).
            c = zmp_com_controller.command(zmp=np.zeros(2), **refs)
            gain = zmp_com_controller.k_zmp / (w * sh)
            p_true = (x + (ch * v - c + zmp_com_controller.k_zmp * disturbance[k]) / (w * sh)) / (1.0 + gain)
            com_dot_cmd[k] = zmp_com_controller.step(zmp=p_true - disturbance[k], **refs)
        zmp[k] = p_true
        x, v = lip_step(x, v, p_true, w, dt)
    dcm_sim = com + com_dot / w
    return LIPTrackingResult(t=traj.t, com=com, com_dot=com_dot, dcm=dcm_sim, zmp=zmp, zmp_cmd=zmp_cmd,
                             com_dot_cmd=com_dot_cmd, dcm_error=dcm_sim - traj.dcm)
