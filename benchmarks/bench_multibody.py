"""Benchmark of the §1.2 kinematics on iCub v2.7: from-scratch numpy tree vs fast path vs raw pinocchio.

Workload at one random configuration, the kinematics of one whole-body control step: forward
kinematics, the poses of l_sole, r_sole, l_hand, r_hand as numpy arrays, their mixed Jacobians, and
the mixed centroidal momentum matrix.

* ``Kinematics`` (adherent_lite.kinematics, stateful): one validated ``update`` then the queries;
* ``PinocchioKinematics`` (stateless calls, each an update and a query) and ``KinematicTree``
  (adherent_lite.multibody, numpy), both with the same API as each other;
* raw pinocchio on a prepared ``q``: ``framesForwardKinematics``, 4 × ``oMf[fid].homogeneous``,
  4 × ``computeFrameJacobian(LOCAL_WORLD_ALIGNED)``, ``computeCentroidalMap``. It does less work:
  no input validation, and no conversion of the base columns to the mixed system velocity.

A second line times the poses of all 428 frames as one numpy array (``Kinematics.frame_poses()``)
against raw pinocchio's ``framesForwardKinematics`` plus ``oMf[i].homogeneous`` for every frame. A
third repeats the workload this benchmark used before the stateful path existed: all 428 frame
poses as numpy (ours) against ``framesForwardKinematics`` leaving them inside ``pinocchio.Data`` (raw).

Run: ``python benchmarks/bench_multibody.py [--repeat 7] [--number 50]``. Prints the best time per
workload of each implementation and the ratios, all measured in the same run.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

from adherent_lite import rigid
from adherent_lite.kinematics import Kinematics, PinocchioKinematics
from adherent_lite.multibody import KinematicTree
from adherent_lite.robots import icub

FRAMES = ("l_sole", "r_sole", "l_hand", "r_hand")


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--number", type=int, default=50)
    args = parser.parse_args(argv)

    robot = icub()
    tree = KinematicTree.from_robot(robot)
    stateless = PinocchioKinematics.from_robot(robot)
    kin = Kinematics.from_robot(robot)
    rng = np.random.default_rng(0)
    H = rigid.transform(rigid.exp_so3(rng.normal(size=3)), rng.normal(size=3))
    s = robot.random_joints(rng)

    model, data = robot.model, robot.new_data()
    q = robot.q_pin(H, s)
    fids = [robot.frame_id(f) for f in FRAMES]
    all_fids = [robot.frame_id(f) for f in kin.frame_names]

    def stateful():
        kin.update(H, s)
        for f in FRAMES:
            kin.frame_pose(f)
            kin.jacobian(f, representation="mixed")
        kin.centroidal_momentum_matrix(representation="mixed")

    def calls(obj):
        def run():
            for f in FRAMES:
                obj.forward_kinematics(H, s, f)
                obj.jacobian(H, s, f, representation="mixed")
            obj.centroidal_momentum_matrix(H, s, representation="mixed")
        return run

    def raw():
        pin.framesForwardKinematics(model, data, q)
        for fid in fids:
            data.oMf[fid].homogeneous
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.computeCentroidalMap(model, data, q)

    def all_ours():
        kin.update(H, s).frame_poses()

    def all_raw():
        pin.framesForwardKinematics(model, data, q)
        np.array([data.oMf[i].homogeneous for i in all_fids])

    def old_ours():
        kin.update(H, s).frame_poses()
        for f in FRAMES:
            kin.jacobian(f, representation="mixed")
        kin.centroidal_momentum_matrix(representation="mixed")

    def old_raw():
        pin.framesForwardKinematics(model, data, q)
        for fid in fids:
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.computeCentroidalMap(model, data, q)

    def best(fn, number):
        fn()  # warm-up
        return min(timeit.repeat(fn, repeat=args.repeat, number=number)) / number

    times = {"stateful fast path (Kinematics)": best(stateful, args.number),
             "stateless calls (PinocchioKinematics)": best(calls(stateless), args.number),
             "from-scratch (KinematicTree)": best(calls(tree), max(1, args.number // 20)),
             "raw pinocchio": best(raw, args.number)}
    all_frames = {"ours": best(all_ours, args.number), "raw": best(all_raw, args.number)}
    old = {"ours": best(old_ours, args.number), "raw": best(old_raw, args.number)}

    print(f"iCub v2.7: FK + {len(FRAMES)} frame poses + {len(FRAMES)} mixed Jacobians + mixed CMM")
    for name, t in times.items():
        print(f"  {name:40s} {t * 1e3:9.4f} ms   {t / times['raw pinocchio']:7.1f}x raw pinocchio")
    print(f"poses of all {len(all_fids)} frames as numpy: Kinematics {all_frames['ours'] * 1e3:.4f} ms, "
          f"raw pinocchio {all_frames['raw'] * 1e3:.4f} ms ({all_frames['ours'] / all_frames['raw']:.2f}x)")
    print(f"previous workload (all frame poses + {len(FRAMES)} mixed Jacobians + mixed CMM): Kinematics "
          f"{old['ours'] * 1e3:.4f} ms, raw pinocchio {old['raw'] * 1e3:.4f} ms ({old['ours'] / old['raw']:.1f}x)")
    return times


if __name__ == "__main__":
    main()
