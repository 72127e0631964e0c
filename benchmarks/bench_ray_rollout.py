"""PPO rollouts on Ray actors vs gymnasium's AsyncVectorEnv, push recovery (thesis §4.2.2), in one run.

Both backends hold the same trainer (``thesis_push_recovery`` preset: 512-128 ReLU actor and critic)
on ``--workers`` copies of :class:`~adherent_lite.envs.PushRecoveryEnv` (default configuration:
randomization and pushes), one process per env: ``AsyncVectorEnv`` subprocesses, or one Ray actor
per env on a local runtime. Each iteration collects ``--steps`` steps of every env; the iterations
of the two backends alternate (so load from other processes hits both alike) after one warm-up
iteration each (env resets, first weight transfer). Reported:

* agent steps/s of each backend (wall clock of ``collect``) and the ratio Ray / vector env;
* Ray's overhead per iteration: the collect time beyond the slowest worker's own rollout time
  (weights broadcast, task scheduling, batch transfer, assembly) — the ``ray_overhead_s`` log column;
* the per-worker rate: agent steps per second of a worker's own rollout, in wall time (what this
  shared machine gave) and in the worker's CPU time (what a dedicated core would give);
* a paper estimate of one thesis run (20 M agent steps, batches of 10 000 -> 2 000 iterations) on
  32 and 128 workers, one env each: per iteration ``ceil(10 000 / W)`` steps at the measured
  per-worker rate (both kinds), plus the measured overhead, plus the learner's update, measured here
  in CPU time on one 10 000-sample batch (32 epochs of minibatch 512) with a stand-in env of the
  same spaces. It assumes a core per worker, the overhead not growing with W, and the learner on
  one core of the driver (``torch_threads=1``); on a cluster the update takes what its driver gives.

Run: ``nice -n 10 python benchmarks/bench_ray_rollout.py [--workers 2] [--steps 100] [--iterations 3]``.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium
import numpy as np
import torch

from adherent_lite.budget import THESIS_TIMESTEPS
from adherent_lite.envs.training import make_env_fn
from adherent_lite.rl import PPO, PRESETS
from adherent_lite.rl.config import torch_threads
from adherent_lite.rl.ray_rollout import ray_backend


class StandIn(gymnasium.Env):
    """Random 62-D observations and 23-D actions: the push-recovery spaces at no simulation cost."""

    observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (62,), np.float64)
    action_space = gymnasium.spaces.Box(-np.pi, np.pi, (23,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.normal(size=62), {}

    def step(self, action):
        self.t += 1
        return self.np_random.normal(size=62), float(self.np_random.normal()), False, self.t >= 250, {}


def update_seconds(seed: int = 0) -> float:
    """CPU seconds of one thesis-sized PPO update (batch 10 000, 32 epochs, minibatch 512, one thread).

    One ``learn`` iteration on the stand-in env minus one stand-in rollout of the same size, both in
    process CPU time (one thread does all the work), so other load on the machine does not count.
    """
    with PPO.from_preset("thesis_push_recovery", StandIn, seed=seed, n_envs=32) as ppo:
        with torch_threads(1):
            t0 = time.process_time()
            ppo.rollouts.collect(ppo.policy, ppo.value, torch.Generator().manual_seed(seed), ppo.steps_per_env)
            collect = time.process_time() - t0
        t0 = time.process_time()
        ppo.learn(PRESETS["thesis_push_recovery"]["batch_size"], progress=False)
        return time.process_time() - t0 - collect


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2, help="envs = processes = Ray actors (default 2)")
    ap.add_argument("--steps", type=int, default=100, help="agent steps per env per iteration (default 100)")
    ap.add_argument("--iterations", type=int, default=3, help="timed iterations per backend (default 3)")
    args = ap.parse_args(argv)
    n = args.workers
    cfg = dict(n_envs=n, batch_size=n * args.steps, minibatch_size=min(512, n * args.steps))
    vec = PPO.from_preset("thesis_push_recovery", make_env_fn(), seed=0, vectorization="async", **cfg)
    t0 = time.perf_counter()
    dist = PPO.from_preset("thesis_push_recovery", make_env_fn(), seed=0, backend=ray_backend(n, "local"), **cfg)
    print(f"Ray: runtime and {n} workers up in {time.perf_counter() - t0:.1f} s")
    walls = {"vector": [], "ray": []}
    overhead, worker_rate, worker_cpu_rate = [], [], []
    try:
        for it in range(args.iterations + 1):
            for name, ppo in (("vector", vec), ("ray", dist)):
                t0 = time.perf_counter()
                buf = ppo.rollouts.collect(ppo.policy, ppo.value, torch.Generator().manual_seed(it), args.steps)
                wall = time.perf_counter() - t0
                if it == 0:
                    continue  # warm-up
                walls[name].append(wall)
                if name == "ray":
                    overhead.append(buf["log"]["ray_overhead_s"])
                    worker_rate += [args.steps / w for w, _ in buf["worker_seconds"]]
                    worker_cpu_rate += [args.steps / c for _, c in buf["worker_seconds"]]
    finally:
        vec.close()
        dist.close()
    rate = {k: n * args.steps / np.median(v) for k, v in walls.items()}
    ovh = float(np.median(overhead))
    per_worker = {"wall": float(np.median(worker_rate)), "cpu": float(np.median(worker_cpu_rate))}
    print(f"{n} envs x {args.steps} steps per iteration, median of {args.iterations} iterations each:")
    print(f"  AsyncVectorEnv : {rate['vector']:7.1f} agent steps/s")
    print(f"  Ray ({n} actors) : {rate['ray']:7.1f} agent steps/s   ratio Ray / vector = {rate['ray'] / rate['vector']:.3f}")
    print(f"  Ray overhead per iteration: {1e3 * ovh:.1f} ms (median; all: "
          f"{', '.join(f'{1e3 * x:.1f}' for x in overhead)} ms)")
    print(f"  per-worker rate: {per_worker['wall']:.1f} steps/s of wall time, {per_worker['cpu']:.1f} of CPU time")
    upd = update_seconds()
    batch = PRESETS["thesis_push_recovery"]["batch_size"]
    iterations = math.ceil(THESIS_TIMESTEPS / batch)
    print(f"learner: one update of a {batch}-sample batch (32 epochs, minibatch 512) takes {upd:.1f} CPU s here")
    print(f"paper estimate of one thesis run ({THESIS_TIMESTEPS:,} steps = {iterations} iterations):")
    for kind, label in (("wall", "at the wall-time rate measured here"), ("cpu", "at the CPU-time rate (dedicated cores)")):
        print(f"  {label} ({per_worker[kind]:.1f} steps/s per worker):")
        for w in (32, 128):
            rollout = math.ceil(batch / w) / per_worker[kind]
            hours = iterations * (rollout + ovh + upd) / 3600
            print(f"    {w:3d} workers: rollout {rollout:5.1f} s + overhead {ovh:.2f} s + update {upd:.1f} s per "
                  f"iteration -> {hours:5.1f} h ({100 * upd / (rollout + ovh + upd):.0f} % of it in the learner)")


if __name__ == "__main__":
    main()
