"""Walking control for the LIP and iCub (thesis §6.1): footstep plans, DCM and swing-foot planners,
and the instantaneous DCM and ZMP-CoM controllers.

Taught in ``book/03_lip_zmp_dcm.ipynb``.

Modules: :mod:`~adherent_lite.control.footsteps` (plan type and support phases),
:mod:`~adherent_lite.control.dcm_planner` (Eqs. 6.1.1–6.1.3), :mod:`~adherent_lite.control.swing_foot`
(Eqs. 6.1.4–6.1.6), :mod:`~adherent_lite.control.controllers` (Eqs. 6.1.7–6.1.9),
:mod:`~adherent_lite.control.lip_tracking` (closed-loop LIP simulation),
:mod:`~adherent_lite.control.wholebody_qp` (the whole-body velocity QP of Eq. 6.2.2, imported on its own),
:mod:`~adherent_lite.control.splines` (shared cubic pieces).

>>> from adherent_lite.control import Footstep, plan_dcm, DCMController, ZMPCoMController
>>> steps = [Footstep(foot="left", position=(0.0, 0.08), yaw=0.0, t_on=0.0, t_off=1.6),
...          Footstep(foot="right", position=(0.0, -0.08), yaw=0.0, t_on=0.0, t_off=0.8),
...          Footstep(foot="right", position=(0.2, -0.08), yaw=0.0, t_on=1.2, t_off=float("inf")),
...          Footstep(foot="left", position=(0.2, 0.08), yaw=0.0, t_on=2.0, t_off=float("inf"))]
>>> traj = plan_dcm(steps, com_height=0.53, dt=0.01)
>>> traj.dcm.shape, traj.com.shape
((241, 2), (241, 2))
"""

from adherent_lite.control.controllers import DCMController, ZMPCoMController
from adherent_lite.control.dcm_planner import DCMPlan, DCMTrajectory, plan_dcm
from adherent_lite.control.footsteps import ContactSchedule, Footstep, Phase, contact_schedule, straight_walk
from adherent_lite.control.lip_tracking import LIPTrackingResult, simulate_lip_tracking
from adherent_lite.control.swing_foot import FootTrajectory, plan_swing_feet, time_law

__all__ = [
    "Footstep",
    "Phase",
    "ContactSchedule",
    "contact_schedule",
    "straight_walk",
    "DCMPlan",
    "DCMTrajectory",
    "plan_dcm",
    "FootTrajectory",
    "plan_swing_feet",
    "time_law",
    "DCMController",
    "ZMPCoMController",
    "LIPTrackingResult",
    "simulate_lip_tracking",
]
