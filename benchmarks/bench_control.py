"""Benchmark of the §6.1 planners and controllers, each against a peer measured in the same run.

* **DCM planner**: ``plan_dcm`` for a 20-step straight walk sampled at 1 kHz (≈ 24 000 samples:
  DCM, its velocity, ZMP and the exact CoM of Eq. 1.3.26), against two peers that produce the same
  samples: (a) a per-sample Python loop calling the same plan's evaluator on one time at a time
  (what a naive control loop does), and (b) ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8)
  integrating the CoM ODE ẋ = −ω (x − ξ(t)) with the planned DCM, the usual way to get the CoM
  when no closed form is at hand; its deviation from our closed form is printed too.
* **Swing feet**: ``plan_swing_feet`` for the same plan and times (no peer; absolute time).
* **Controllers**: one ``DCMController.step`` (Eq. 6.1.7) and one ``ZMPCoMController.step``
  (Eq. 6.1.9), against the bare numpy expressions of the same laws with no input checking (the
  ratio is the cost of validation and of the object).

Run: ``python benchmarks/bench_control.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np
from scipy.integrate import solve_ivp

from adherent_lite.control import (DCMController, DCMPlan, ZMPCoMController, plan_dcm, plan_swing_feet,
                                   straight_walk)
from adherent_lite.control.dcm_planner import time_grid


def best(fn, repeat: int, number: int = 1) -> float:
    return min(timeit.repeat(fn, repeat=repeat, number=number)) / number


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)

    steps = straight_walk(20, step_length=0.1, ss_duration=0.8, ds_duration=0.4, initial_ds_duration=1.0)
    dt, height = 1e-3, 0.53
    traj = plan_dcm(steps, com_height=height, dt=dt)
    n, w = len(traj.t), traj.omega
    print(f"plan: 20 steps, {traj.t[-1]:.1f} s at 1 kHz = {n} samples")

    t_ours = best(lambda: plan_dcm(steps, com_height=height, dt=dt), args.repeat)
    plan = DCMPlan(steps, height)
    grid = time_grid(plan.t_start, plan.t_end, dt)

    def per_sample():
        for t in grid:
            plan.sample(np.array([t]))

    t_loop = best(per_sample, max(1, args.repeat // 2))

    def ivp():
        return solve_ivp(lambda t, x: -w * (x - plan.sample(np.array([t])).dcm[0]), (grid[0], grid[-1]),
                         traj.com[0], t_eval=grid, rtol=1e-8, atol=1e-10)

    start = time.perf_counter()
    sol = ivp()
    t_ivp = time.perf_counter() - start
    ivp_err = float(np.max(np.abs(sol.y.T - traj.com)))
    t_swing = best(lambda: plan_swing_feet(steps, traj.t), args.repeat)

    print(f"  plan_dcm (vectorized, closed-form CoM) : {1e3 * t_ours:9.2f} ms")
    print(f"  peer: per-sample Python loop            : {1e3 * t_loop:9.2f} ms   ratio {t_loop / t_ours:7.1f}x")
    print(f"  peer: solve_ivp of the CoM ODE alone    : {1e3 * t_ivp:9.2f} ms   ratio {t_ivp / t_ours:7.1f}x"
          f"   (max |CoM_ivp - CoM_ours| = {ivp_err:.1e} m)")
    print(f"  plan_swing_feet (both feet)             : {1e3 * t_swing:9.2f} ms")

    dcm_ctrl, zmp_ctrl = DCMController(omega=w, dt=0.01), ZMPCoMController(omega=w, dt=0.01)
    xi, xi_ref, xi_dot_ref = np.array([0.01, 0.02]), np.array([0.0, 0.02]), np.array([0.1, 0.0])
    x, p, x_ref, x_dot_ref = np.array([0.0, 0.01]), np.array([0.0, 0.05]), np.array([0.0, 0.0]), np.array([0.1, 0.0])
    p_ref = np.array([0.01, 0.04])
    kp, ki, integral = dcm_ctrl.kp, dcm_ctrl.ki, np.zeros(2)
    k_com, k_zmp = zmp_ctrl.k_com, zmp_ctrl.k_zmp
    number = 2000

    def bare_dcm():
        e = xi - xi_ref
        return xi_ref - xi_dot_ref / w + kp * e + ki * (integral + 0.01 * e)

    def bare_zmp():
        return x_dot_ref - k_zmp * (p_ref - p) + k_com * (x_ref - x)

    t_dcm = best(lambda: dcm_ctrl.step(dcm=xi, dcm_ref=xi_ref, dcm_dot_ref=xi_dot_ref), args.repeat, number)
    t_dcm_bare = best(bare_dcm, args.repeat, number)
    t_zmp = best(lambda: zmp_ctrl.step(com=x, zmp=p, com_ref=x_ref, com_dot_ref=x_dot_ref, zmp_ref=p_ref), args.repeat, number)
    t_zmp_bare = best(bare_zmp, args.repeat, number)
    print("controller step (one call):")
    print(f"  DCMController.step    : {1e6 * t_dcm:7.2f} us   bare numpy Eq. 6.1.7: {1e6 * t_dcm_bare:6.2f} us"
          f"   ratio {t_dcm / t_dcm_bare:5.1f}x")
    print(f"  ZMPCoMController.step : {1e6 * t_zmp:7.2f} us   bare numpy Eq. 6.1.9: {1e6 * t_zmp_bare:6.2f} us"
          f"   ratio {t_zmp / t_zmp_bare:5.1f}x")
    return {"plan_dcm_s": t_ours, "loop_s": t_loop, "ivp_s": t_ivp, "swing_s": t_swing,
            "dcm_step_s": t_dcm, "zmp_step_s": t_zmp}


if __name__ == "__main__":
    main()
