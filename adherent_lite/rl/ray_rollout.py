"""PPO rollouts on Ray actors: the learner stays in the driver, the environments go to a cluster (thesis §4.2.2).

The thesis collected its push-recovery experience with 32 RLlib rollout workers on Ray. Here
:class:`RayRollouts` is a drop-in rollout backend of :class:`~adherent_lite.rl.ppo.PPO` (same batch
layout, same logs and checkpoints as the gymnasium vector env of :class:`~adherent_lite.rl.rollout.Rollouts`):
``PPO(env_fn, backend=ray_backend(n_workers=32, address="auto"), n_envs=32, ...)``.

* **Workers.** The ``n_envs`` environments are split in contiguous blocks over ``n_workers`` Ray
  actors (:class:`RolloutWorker`, one CPU each), each with a synchronous vector env of its block and
  its own copy of the policy and value networks.
* **Broadcast.** Every iteration the driver puts the network weights, the exploration-noise generator
  state and the observation statistics into Ray's object store once (``ray.put``); every worker
  reads that one object (shared memory on a node) instead of receiving its own pickled copy.
* **Same batch as one machine.** Env ``k`` is reset with seed ``env_seed + k`` and draws row ``k``
  of the noise one vector env of all ``n_envs`` envs would draw (``shard`` of
  :class:`~adherent_lite.rl.rollout.Rollouts`), so without observation normalization the batch equals
  the single-machine batch up to float rounding of the networks evaluated on smaller batches.
* **Observation statistics.** A worker normalizes with the driver's statistics updated by its own
  observations during the rollout, and returns the statistics of the raw observations it saw; the
  driver merges them into its running statistics (Chan et al.'s parallel combination,
  :meth:`~adherent_lite.rl.policies.RunningMeanStd.merge`), which therefore equal the one-pass
  statistics of every observation collected. With normalization the rollouts themselves differ from
  the single-machine ones, where every env sees every other env's observations step by step.
* **Failures.** A worker that dies (node lost, process killed) is replaced by a fresh actor on the
  same block (its envs reseeded, the recorded ``envs.call`` calls, e.g. the curriculum's
  ``configure``, replayed) and its partial rollout is dropped: the iteration trains on the other
  workers' batch, and the log row says ``workers_lost``. A worker whose environments cannot be built
  raises instead.

Each log row gets ``workers``, ``workers_lost`` and ``ray_overhead_s`` (the collect time beyond the
slowest worker's own rollout time: broadcast, scheduling, transfers, batch assembly). Connecting is
:mod:`adherent_lite.rl.cluster`; Ray is imported only when a backend is built.
"""

from __future__ import annotations

import functools
import os
import time
from typing import Callable

import numpy as np
import torch

from adherent_lite.checks import as_count
from adherent_lite.rl.cluster import check_address, connect, require_ray
from adherent_lite.rl.config import torch_threads
from adherent_lite.rl.policies import GaussianPolicy, RunningMeanStd, ValueNet
from adherent_lite.rl.rollout import Rollouts, RolloutsBase

STEP_KEYS = ("obs", "u", "mean", "logp", "values", "rewards", "terminated", "truncated", "final_values")
"""The per-step arrays of a batch, shape (n_steps, n_envs[, dim]), joined along the env axis."""


def ray_backend(n_workers: int, address: str | None = "local") -> Callable:
    """A ``PPO(backend=...)`` running the rollouts on ``n_workers`` Ray actors (:class:`RayRollouts`).

    ``address``: see :mod:`adherent_lite.rl.cluster` (``None``: the runtime this process is connected to).
    """
    n_workers = as_count(n_workers, "n_workers")
    if address is not None:
        check_address(address)
    return functools.partial(RayRollouts, n_workers=n_workers, address=address)


class RolloutWorker:
    """Envs ``first ... first + count - 1`` of ``total`` and copies of the two networks (a Ray actor's state).

    A plain class, run as an actor by :class:`WorkerPool`; ``config`` is the PPO configuration.
    """

    def __init__(self, env_fn: Callable, config: dict, first: int, count: int, total: int):
        c = {**config, "n_envs": count, "vectorization": "sync"}
        self.rollouts = Rollouts(env_fn, c, env_seed=0, shard=(first, total))
        self.threads = c["torch_threads"]
        obs_dim, act_dim = self.rollouts.obs_dim, self.rollouts.act_dim
        self.policy = GaussianPolicy(obs_dim, act_dim, c["hidden"], c["activation"], c["log_std_init"], c["learn_std"])
        self.value = ValueNet(obs_dim, c["value_hidden"], c["activation"])
        self.noise = torch.Generator()

    def spaces(self) -> tuple:
        """Observation and action space of one environment."""
        return self.rollouts.envs.single_observation_space, self.rollouts.envs.single_action_space

    def collect(self, weights: dict, env_seed: int, n_steps: int) -> dict:
        """One rollout with the broadcast ``weights``; the batch of :meth:`Rollouts.collect` plus
        ``noise_state`` (the generator after it), ``seconds`` and ``cpu_seconds`` (wall and CPU time spent here)."""
        t0, c0 = time.perf_counter(), time.process_time()
        self.policy.load_state_dict(weights["policy"])
        self.value.load_state_dict(weights["value"])
        self.noise.set_state(weights["noise"])
        if self.rollouts.obs_rms is not None:
            self.rollouts.obs_rms.load_state_dict(weights["obs_rms"])
        self.rollouts.env_seed = env_seed  # used when the envs are (re)started
        with torch_threads(self.threads):
            buf = self.rollouts.collect(self.policy, self.value, self.noise, n_steps)
        buf["noise_state"] = self.noise.get_state()
        buf["seconds"], buf["cpu_seconds"] = time.perf_counter() - t0, time.process_time() - c0
        return buf

    def call(self, name: str, args: tuple, kwargs: dict) -> tuple:
        """``envs.call(name, *args, **kwargs)`` on this worker's envs."""
        return self.rollouts.envs.call(name, *args, **kwargs)


class WorkerPool:
    """The rollout actors of a :class:`RayRollouts` (its ``envs``), one contiguous block of envs each.

    :meth:`call` reaches every environment like a gymnasium vector env's ``call`` and is recorded, so
    a replacement worker replays the calls in order before its first rollout.
    """

    def __init__(self, ray, env_fn: Callable, config: dict, n_workers: int):
        self.n_envs = config["n_envs"]
        sizes = [len(b) for b in np.array_split(np.arange(self.n_envs), n_workers)]
        self.blocks = [(int(sum(sizes[:k])), sizes[k]) for k in range(n_workers)]
        """``(first env, number of envs)`` of each worker."""
        self.calls: list[tuple] = []
        self.generations = [0] * n_workers
        """How many times each worker was replaced."""
        self._ray, self._args = ray, (env_fn, config)
        self._actor = ray.remote(num_cpus=1)(RolloutWorker)
        self.workers = [self._start(k) for k in range(n_workers)]

    def _start(self, k: int):
        first, count = self.blocks[k]
        worker = self._actor.remote(*self._args, first, count, self.n_envs)
        for name, args, kwargs in self.calls:
            worker.call.remote(name, args, kwargs)  # an actor runs its calls in submission order
        return worker

    def _replace(self, k: int, err) -> None:
        if err.actor_init_failed:
            raise RuntimeError(f"rollout worker {k} could not be started: {err}") from err
        self._ray.kill(self.workers[k])
        self.generations[k] += 1
        self.workers[k] = self._start(k)

    def spaces(self) -> tuple:
        """The spaces of one environment, once every worker has started (RuntimeError if one cannot)."""
        try:
            return self._ray.get([w.spaces.remote() for w in self.workers])[0]
        except self._ray.exceptions.RayActorError as err:
            self.close()
            raise RuntimeError(f"a rollout worker could not be started: {err}") from err

    def env_seed(self, k: int, env_seed: int) -> int:
        """Reset seed of worker ``k``'s first env: ``env_seed + first``, shifted by ``n_envs`` per replacement."""
        return env_seed + self.n_envs * self.generations[k] + self.blocks[k][0]

    def call(self, name: str, *args, **kwargs) -> tuple:
        """``name(*args, **kwargs)`` on every environment (an attribute's value if not callable), in env order."""
        refs = [w.call.remote(name, args, kwargs) for w in self.workers]
        out = []
        for k, ref in enumerate(refs):
            try:
                out.extend(self._ray.get(ref))
            except self._ray.exceptions.RayActorError as err:
                self._replace(k, err)
                out.extend(self._ray.get(self.workers[k].call.remote(name, args, kwargs)))
        self.calls.append((name, args, kwargs))
        return tuple(out)

    def collect(self, weights, env_seed: int, n_steps: int) -> tuple[list[tuple[int, dict]], list[int]]:
        """One rollout on every worker: ``[(k, batch)]`` of the workers that finished, and the lost ``k``
        (replaced already)."""
        refs = [w.collect.remote(weights, self.env_seed(k, env_seed), n_steps) for k, w in enumerate(self.workers)]
        done, lost = [], []
        for k, ref in enumerate(refs):
            try:
                done.append((k, self._ray.get(ref)))
            except self._ray.exceptions.RayActorError as err:
                lost.append(k)
                self._replace(k, err)
        return done, lost

    def close(self) -> None:
        for worker in self.workers:
            self._ray.kill(worker)
        self.workers = []


class RayRollouts(RolloutsBase):
    """Rollouts of ``config["n_envs"]`` environments on ``n_workers`` Ray actors (see the module notes).

    ``address``: where Ray runs (:func:`adherent_lite.rl.cluster.connect`; ``None``: the runtime this
    process is already connected to). Closing it kills the workers and, if it connected this process
    to Ray, disconnects (and stops a ``"local"`` runtime). ValueError if ``n_workers`` exceeds
    ``n_envs`` or the cluster's CPUs.
    """

    def __init__(self, env_fn: Callable, config: dict, env_seed: int, n_workers: int, address: str | None = "local"):
        ray = require_ray()
        n_workers = as_count(n_workers, "n_workers")
        if n_workers > config["n_envs"]:
            raise ValueError(f"n_workers ({n_workers}) must not exceed n_envs ({config['n_envs']}): each worker owns at "
                             "least one environment")
        if address is None and not ray.is_initialized():
            raise RuntimeError("address=None uses the Ray runtime of this process: call ray.init() first or give an address")
        self._ray, self.n_workers = ray, n_workers
        self._connected = address is not None and connect(address, num_cpus=max(n_workers, os.cpu_count() or 1))
        try:
            cpus = ray.cluster_resources().get("CPU", 0)
            if cpus < n_workers:
                raise ValueError(f"the Ray cluster has {cpus:g} CPUs, fewer than the {n_workers} rollout workers "
                                 "(one CPU each); lower --workers or add nodes")
            pool = WorkerPool(ray, env_fn, config, n_workers)
            try:
                super().__init__(*pool.spaces(), config, env_seed)
            except BaseException:
                pool.close()
                raise
        except BaseException:
            self._disconnect()
            raise
        self.envs = pool

    def _disconnect(self) -> None:
        if self._connected and self._ray.is_initialized():
            self._ray.shutdown()
        self._connected = False

    def close(self) -> None:
        """Kill the workers; disconnect from Ray if this backend connected."""
        super().close()
        self._disconnect()

    def collect(self, policy, value, noise: torch.Generator, n_steps: int) -> dict:
        """One rollout of ``n_steps`` steps on every worker; the batch of :meth:`Rollouts.collect`
        (envs of lost workers left out) plus ``"log"``: ``workers, workers_lost, ray_overhead_s``, and
        ``worker_seconds``: (wall, CPU) seconds of each finished worker's own rollout."""
        t0 = time.perf_counter()
        weights = self._ray.put({"policy": policy.state_dict(), "value": value.state_dict(), "noise": noise.get_state(),
                                 "obs_rms": None if self.obs_rms is None else self.obs_rms.state_dict()})
        done, lost = self.envs.collect(weights, self.env_seed, n_steps)
        if not done:
            raise RuntimeError(f"all {self.n_workers} rollout workers died during one rollout")
        bufs = [b for _, b in done]
        buf = {key: np.concatenate([b[key] for b in bufs], axis=1) for key in STEP_KEYS}
        buf["last_value"] = np.concatenate([b["last_value"] for b in bufs])
        noise.set_state(bufs[0]["noise_state"])  # every worker drew the same noise for all envs
        buf["obs_stats"] = None
        if self.obs_rms is not None:
            buf["obs_stats"] = RunningMeanStd(self.obs_dim, clip=self.obs_rms.clip)
            for b in bufs:
                buf["obs_stats"].merge(b["obs_stats"])
            self.obs_rms.merge(buf["obs_stats"])
        log = [(t, self.envs.blocks[k][0] + i, ep) for k, b in done for t, i, ep in b["episode_log"]]
        buf["episode_log"] = sorted(log, key=lambda e: e[:2])  # the single-machine order: by step, then env
        self.episodes.extend(ep for _, _, ep in buf["episode_log"])
        buf["episodes"] = len(log)
        buf["worker_seconds"] = [(b["seconds"], b["cpu_seconds"]) for b in bufs]
        overhead = time.perf_counter() - t0 - max(b["seconds"] for b in bufs)
        buf["log"] = {"workers": self.n_workers, "workers_lost": len(lost), "ray_overhead_s": overhead}
        return buf
