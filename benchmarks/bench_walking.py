"""Speed of one ADHERENT control step (thesis §6.4.1: 100 Hz on a 4th-gen i7; goal here ≤ 1 ms).

One step = postural extractor + planner sample + kinematics update + DCM and ZMP-CoM controllers +
building and solving the whole-body QP (Eq. 6.2.2), on the measured state of the standing iCub with
a forward footstep plan. Peers in the same run: the same step with each QP solver of
:data:`adherent_lite.control.wholebody_qp.SOLVERS`, and the QP alone through each solver and through
cvxpy (parametrized once, re-solved each step with OSQP and Clarabel).

    python benchmarks/bench_walking.py [--repeats 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def timed(fn, repeats: int) -> float:
    """Median seconds of ``fn()`` over ``repeats`` calls (after 20 warm-up calls)."""
    for _ in range(20):
        fn()
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return float(np.median(out))


def main(repeats: int = 300) -> dict:
    import cvxpy as cp

    from adherent_lite.control import straight_walk
    from adherent_lite.control.wholebody_qp import SOLVERS
    from adherent_lite.envs.config import postural_configuration
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.sim import ICubSim
    from adherent_lite.walking import PosturalExtractor, WalkingController

    sim = ICubSim()
    robot = sim.robot
    s0 = postural_configuration(robot)
    sim.reset(joint_positions=s0)
    sim.step(500)
    H, s, nu = sim.state()
    zmp = sim.zmp()
    kin = Kinematics.from_robot(robot)
    kin.update(H, s, nu)
    Hl, Hr = kin.frame_pose("l_sole"), kin.frame_pose("r_sole")
    steps = straight_walk(10, step_length=0.08, step_width=Hl[1, 3] - Hr[1, 3], start=(Hl[0, 3], 0.0))
    t = np.arange(0.0, 12.0, 0.01)
    frames = np.arange(0.0, 12.0, 1 / 60)
    postural = PosturalExtractor(frames, np.tile(s0, (len(frames), 1)))
    com = kin.com()
    start = time.perf_counter()
    ctrls = {name: WalkingController(kin, steps, t, 0.01, com[2] - Hl[2, 3], com, robot.joint_indices("controlled"),
                                     robot.lower_limits, robot.upper_limits, ground_z=Hl[2, 3], solver=name)
             for name in SOLVERS}
    plan_ms = (time.perf_counter() - start) / len(SOLVERS) * 1e3
    k = 150  # inside the first single support

    results = {}
    for name, ctrl in ctrls.items():
        def step(ctrl=ctrl):
            s_ref, s_dot_ref = postural.at(t[k])
            ctrl.plan.sample(t[k:k + 1])  # the planner query a streaming source would make
            ctrl.step(k, H, s, nu, zmp, s_ref, s_dot_ref)
        results[f"control step ({name})"] = timed(step, repeats)
    ctrl = ctrls["daqp"]
    problem = ctrl.qp.build(ctrl.foot_targets(k), np.r_[com[:2], com[2]], np.zeros(3), s0, np.zeros(32))
    results["QP build (kinematics queries)"] = timed(
        lambda: ctrl.qp.build(ctrl.foot_targets(k), com, np.zeros(3), s0, np.zeros(32)), repeats)
    for name, c in ctrls.items():
        results[f"QP solve ({name})"] = timed(lambda c=c: c.qp.solve_qp(*problem), repeats)

    P, q, A, b, lb, ub = problem
    x = cp.Variable(len(q))
    Pp, qp_, bp, lp, up = (cp.Parameter(P.shape, PSD=True), cp.Parameter(len(q)), cp.Parameter(len(b)),
                           cp.Parameter(len(lb)), cp.Parameter(len(ub)))
    Ap = cp.Parameter(A.shape)
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, Pp) + qp_ @ x), [Ap @ x == bp, x[6:] >= lp, x[6:] <= up])
    for par, val in ((Pp, P), (qp_, q), (Ap, A), (bp, b), (lp, lb), (up, ub)):
        par.value = val
    for solver in ("OSQP", "CLARABEL"):
        results[f"QP solve (cvxpy + {solver})"] = timed(lambda solver=solver: prob.solve(solver=solver, warm_start=True),
                                                         max(repeats // 10, 10))
    sim.close()

    ref = results["QP solve (daqp)"]
    print(f"DCM plan + swing feet for 10 steps (once per plan): {plan_ms:.2f} ms")
    for name, sec in results.items():
        ratio = f"  ({sec / ref:6.1f}x daqp)" if name.startswith("QP solve") else ""
        print(f"{name:38s} {sec * 1e3:8.3f} ms{ratio}")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    main(parser.parse_args().repeats)
