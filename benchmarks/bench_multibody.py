"""Benchmark of the §1.2 kinematics on iCub v2.7: from-scratch numpy tree vs fast path vs raw pinocchio.

Workload at one random configuration: poses of all frames, the mixed Jacobians of l_sole, r_sole,
l_hand, r_hand, and the mixed centroidal momentum matrix.

* ``KinematicTree`` (adherent_lite.multibody, numpy, validated inputs, mixed conversions);
* ``PinocchioKinematics`` (same API and conventions, pinocchio inside);
* raw pinocchio: ``framesForwardKinematics`` + 4 × ``computeFrameJacobian(LOCAL_WORLD_ALIGNED)`` +
  ``computeCentroidalMap`` on a prepared ``q``. It does less work: no input validation, no conversion
  of the base columns to the mixed system velocity, and frame poses left inside ``pinocchio.Data``.

Run: ``python benchmarks/bench_multibody.py [--repeat 7] [--number 20]``. Prints the best time per
workload of each implementation and the ratios, all measured in the same run.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

from adherent_lite import rigid
from adherent_lite.multibody import KinematicTree, PinocchioKinematics
from adherent_lite.robots import icub

FRAMES = ("l_sole", "r_sole", "l_hand", "r_hand")


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--number", type=int, default=20)
    args = parser.parse_args(argv)

    robot = icub()
    tree = KinematicTree.from_robot(robot)
    fast = PinocchioKinematics.from_robot(robot)
    rng = np.random.default_rng(0)
    H = rigid.transform(rigid.exp_so3(rng.normal(size=3)), rng.normal(size=3))
    s = robot.random_joints(rng)

    model, data = robot.model, robot.new_data()
    q = robot.q_pin(H, s)
    fids = [robot.frame_id(f) for f in FRAMES]

    def ours(kin):
        def run():
            kin.forward_kinematics_all(H, s)
            for f in FRAMES:
                kin.jacobian(H, s, f, representation="mixed")
            kin.centroidal_momentum_matrix(H, s, representation="mixed")
        return run

    def raw():
        pin.framesForwardKinematics(model, data, q)
        for fid in fids:
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.computeCentroidalMap(model, data, q)

    times = {}
    for name, fn in (("from-scratch (KinematicTree)", ours(tree)), ("fast path (PinocchioKinematics)", ours(fast)),
                     ("raw pinocchio", raw)):
        fn()  # warm-up
        times[name] = min(timeit.repeat(fn, repeat=args.repeat, number=args.number)) / args.number

    print(f"iCub v2.7: FK of {len(tree.frame_names)} frames + {len(FRAMES)} mixed Jacobians + mixed CMM")
    for name, t in times.items():
        print(f"  {name:32s} {t * 1e3:9.3f} ms")
    scratch, fastp, rawp = times.values()
    print(f"  ratio from-scratch / raw pinocchio  {scratch / rawp:8.1f}x")
    print(f"  ratio fast path    / raw pinocchio  {fastp / rawp:8.1f}x")
    print(f"  ratio from-scratch / fast path      {scratch / fastp:8.1f}x")
    return times


if __name__ == "__main__":
    main()
