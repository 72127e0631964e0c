"""Retargeting human motion onto iCub (thesis §5.1.1 and §5.3): WBGR plus a kinematically feasible base.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

>>> from adherent_lite.mocap.synth import generate_clip
>>> from adherent_lite.robots import icub
>>> traj = retarget(generate_clip("forward", duration=4.0, seed=0).motion.slice(0, 30), icub())
>>> traj.joint_positions.shape, set(traj.support_foot) <= {"left", "right"}
((30, 32), True)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from adherent_lite import checks
from adherent_lite.retarget.base import BaseMotion, FeasibleBase, feasible_base, wbgr_base
from adherent_lite.retarget.metrics import (joint_limit_violations, orientation_error_summary, support_sliding,
                                            swaying)
from adherent_lite.retarget.trajectory import RetargetedTrajectory
from adherent_lite.retarget.wbgr import (CORRESPONDENCES, SOLVERS, TARGET_LINKS, Calibration, OrientationIK,
                                         link_targets, robot_reference_joints)

BASE_METHODS = ("feasible", "wbgr")


def retarget(motion, robot, *, base: str = "feasible", calibration: Calibration | None = None,
             weights: dict | None = None, flat_feet: bool = True, straight_head: bool = True,
             solver: str = "osqp", max_iterations: int = 20, switch_tolerance: float = 1e-4,
             progress: bool | None = None) -> RetargetedTrajectory:
    """Retarget a human motion (:class:`adherent_lite.mocap.HumanMotion`) onto ``robot``.

    WBGR (thesis §5.1.1): calibration from the reference pose (default
    ``Calibration.from_motion``), Eq. (5.1.1) targets, orientation IK warm-started frame to frame
    (``weights``, ``solver``, ``max_iterations``; the first frame starts from the robot's N-pose and
    gets 10× the iterations). Base: ``"feasible"`` for the kinematically feasible base of Eq.
    (5.3.1), ``"wbgr"`` for the human pelvis position. ``progress`` shows a tqdm bar (None: only on
    a terminal/notebook).
    """
    from tqdm import tqdm

    checks.as_choice(base, "base", BASE_METHODS)
    if motion.n_frames < 2:
        raise ValueError("motion must have at least 2 frames")
    calibration = Calibration.from_motion(motion, robot) if calibration is None else calibration
    if not isinstance(calibration, Calibration):
        raise TypeError(f"calibration must be a Calibration; got {type(calibration).__name__}")
    targets = link_targets(motion, calibration, flat_feet=flat_feet, straight_head=straight_head)
    ik = OrientationIK(robot, TARGET_LINKS, weights=weights, solver=solver, max_iterations=max_iterations)
    N = motion.n_frames
    S = np.zeros((N, robot.n_joints))
    errors = np.zeros((N, len(TARGET_LINKS)))
    iterations = np.zeros(N, dtype=int)
    s = robot_reference_joints(robot)
    first = OrientationIK(robot, TARGET_LINKS, weights=weights, solver=solver, max_iterations=10 * max_iterations)
    s, errors[0], iterations[0] = first.solve(targets[0, 0], targets[0, 1:], s)
    S[0] = s
    for k in tqdm(range(1, N), desc="retargeting", unit="frame", disable=None if progress is None else not progress):
        s, errors[k], iterations[k] = ik.solve(targets[k, 0], targets[k, 1:], s)
        S[k] = s
    R_base = targets[:, 0]
    if base == "feasible":
        pelvis = motion.position("Pelvis")
        xy0 = pelvis[0, :2] if np.all(np.isfinite(pelvis[0])) else np.zeros(2)
        bm = feasible_base(robot, R_base, S, initial_xy=xy0, switch_tolerance=switch_tolerance)
    else:
        bm = wbgr_base(robot, motion.position("Pelvis"), R_base, S)
    H = np.tile(np.eye(4), (N, 1, 1))
    H[:, :3, :3], H[:, :3, 3] = R_base, bm.positions
    velocities = np.gradient(S, motion.t, axis=0)
    return RetargetedTrajectory(t=motion.t.copy(), base_poses=H, joint_positions=S, joint_velocities=velocities,
                                support_foot=bm.support_foot, support_vertex=bm.support_vertex,
                                contact_points=bm.contact_points, orientation_errors=errors,
                                link_names=TARGET_LINKS, joint_names=robot.joint_names, base_method=base,
                                source=motion.source, metadata={"iterations": iterations, "solver": solver})


def read_motion(path):
    """A BVH file (by extension, ``.bvh`` or ``.bvh.gz``) or an ADHERENT/Xsens YARP log (anything else)."""
    from adherent_lite.mocap import read_adherent_log, read_bvh

    path = Path(path)
    return read_bvh(path) if path.name.lower().endswith((".bvh", ".bvh.gz")) else read_adherent_log(path)


def retarget_main(argv=None) -> int:
    """``adherent-lite retarget IN OUT.npz``: retarget a BVH file or ADHERENT log onto iCub v2.7."""
    from adherent_lite.mocap import mirror_motion
    from adherent_lite.robots import icub

    parser = argparse.ArgumentParser(prog="adherent-lite retarget", description=retarget_main.__doc__)
    parser.add_argument("input", help="human motion: .bvh (CMU-style or synthetic) or an ADHERENT data log")
    parser.add_argument("output", help="output .npz (RetargetedTrajectory.save)")
    parser.add_argument("--base", choices=BASE_METHODS, default="feasible",
                        help="feasible = thesis Eq. 5.3.1 (default); wbgr = copy the human pelvis")
    parser.add_argument("--solver", choices=SOLVERS, default="osqp", help="QP solver of the IK (default osqp)")
    parser.add_argument("--fps", type=float, default=None, help="subsample to this rate first (e.g. 60)")
    parser.add_argument("--mirror", action="store_true", help="mirror the motion first (thesis §5.2.1)")
    parser.add_argument("--no-flat-feet", action="store_true", help="track the full foot orientations")
    parser.add_argument("--no-straight-head", action="store_true", help="track the full head orientation")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    motion = read_motion(args.input)
    if args.fps:
        motion = motion.resample(args.fps)
    if args.mirror:
        motion = mirror_motion(motion)
    robot = icub()
    traj = retarget(motion, robot, base=args.base, solver=args.solver, flat_feet=not args.no_flat_feet,
                    straight_head=not args.no_straight_head, progress=False if args.quiet else True)
    path = traj.save(args.output)
    worst = max(orientation_error_summary(traj).items(), key=lambda kv: kv[1][0])
    print(f"wrote {path}: {traj.n_frames} frames, base {traj.base_method}, "
          f"largest mean orientation error {worst[1][0]:.2f} deg ({worst[0]}), "
          f"joint-limit violations: {len(joint_limit_violations(robot, traj.joint_positions))}")
    return 0


__all__ = ["retarget", "retarget_main", "read_motion", "RetargetedTrajectory", "Calibration", "OrientationIK",
           "link_targets", "CORRESPONDENCES", "TARGET_LINKS", "SOLVERS", "BASE_METHODS", "feasible_base", "FeasibleBase",
           "wbgr_base", "BaseMotion", "orientation_error_summary", "support_sliding", "swaying",
           "joint_limit_violations", "robot_reference_joints"]
