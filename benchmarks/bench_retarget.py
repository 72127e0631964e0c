"""Benchmark of the WBGR orientation IK (thesis §5.1.1): frames per second of the QP solvers on the
same clip, warm-started frame to frame exactly as ``retarget`` does.

* ``osqp`` — ours: OSQP called directly, set up once with a fixed sparsity pattern and updated in place;
* ``cvxpy`` — the peer: the same QP written in cvxpy (parameters, compiled once), solved by OSQP;
* ``bvls`` — the same problem as bounded least squares, scipy ``lsq_linear(method="bvls")``.

All three solve identical QPs and agree to ~1e-9 rad (checked here and in tests/test_retarget.py).
The clip is 20 s of synthetic mixed walking at 60 Hz and, when present, the real CMU clip
(``../shared/data/mocap``) subsampled to 60 Hz. The target is >= 600 frames/s (10× real time).

Run: ``python benchmarks/bench_retarget.py [--frames 600] [--cvxpy-frames 150]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from adherent_lite.mocap import CMU_CLIP, read_bvh, shared_mocap_dir
from adherent_lite.mocap.synth import generate_clip
from adherent_lite.retarget import Calibration, OrientationIK, link_targets, retarget, robot_reference_joints
from adherent_lite.robots import icub


def ik_rate(robot, targets, solver: str, frames: int) -> tuple[float, np.ndarray]:
    """Frames per second of the IK over the first ``frames`` frames (first frame solved beforehand)."""
    ik = OrientationIK(robot, solver=solver)
    s, _, _ = OrientationIK(robot, solver=solver, max_iterations=200).solve(
        targets[0, 0], targets[0, 1:], robot_reference_joints(robot))
    out = [s]
    start = time.perf_counter()
    for k in range(1, frames):
        s, _, _ = ik.solve(targets[k, 0], targets[k, 1:], s)
        out.append(s)
    return (frames - 1) / (time.perf_counter() - start), np.array(out)


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--cvxpy-frames", type=int, default=150)
    args = parser.parse_args(argv)
    robot = icub()
    clips = {"synthetic mixed walking": generate_clip("mixed", duration=max(args.frames / 60, 4.0), seed=0).motion}
    if shared_mocap_dir() is not None and (shared_mocap_dir() / CMU_CLIP).is_file():
        clips["CMU 131_01 (60 Hz)"] = read_bvh(shared_mocap_dir() / CMU_CLIP).resample(60)
    results = {}
    for name, motion in clips.items():
        targets = link_targets(motion, Calibration.from_motion(motion, robot))
        n = min(args.frames, motion.n_frames)
        ours, s_ours = ik_rate(robot, targets, "osqp", n)
        bvls, s_bvls = ik_rate(robot, targets, "bvls", n)
        m = min(args.cvxpy_frames, n)
        peer, s_peer = ik_rate(robot, targets, "cvxpy", m)
        diff = max(np.abs(s_ours - s_bvls).max(), np.abs(s_ours[:m] - s_peer).max())
        start = time.perf_counter()
        retarget(motion.slice(0, n), robot)
        whole = n / (time.perf_counter() - start)
        print(f"{name}: {n} frames")
        print(f"  ours  OSQP direct     {ours:8.0f} frames/s")
        print(f"  peer  cvxpy + OSQP    {peer:8.0f} frames/s   ({m} frames)   ratio ours/peer = {ours / peer:5.1f}x")
        print(f"  alt   scipy BVLS      {bvls:8.0f} frames/s   ratio ours/bvls = {ours / bvls:5.2f}x")
        print(f"  max |s_ours - s_other| = {diff:.1e} rad; whole retarget() incl. feasible base: {whole:.0f} frames/s")
        results[name] = ours
    return results


if __name__ == "__main__":
    main()
