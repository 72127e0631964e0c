"""Benchmark of the push-recovery environment (thesis §4.1) against bare PyBullet stepping.

Both loops simulate the same iCub v2.7 in the same PyBullet client, from the same standing state, at
the thesis rates (physics and PD at 1 kHz, 40 physics steps per agent step):

* **env**: ``PushRecoveryEnv.step(zeros)`` — reference integration, delay line, PD, pushes check,
  then the 62-D observation (pinocchio CoM / centroidal momentum / soles, contacts) and the 12
  reward terms with their info dicts;
* **bare**: the minimal loop any simulation of this robot at these rates needs — per physics step
  the joint control (read the joints, set motor targets / PD torques) -> ``stepSimulation``, nothing
  else. The time spent inside ``stepSimulation`` alone is reported too.

Both are measured for the well-damped joint control (``joint_control="damped"``, constraint motors
on legs and torso) and for the explicit PD of the first version (``"explicit_pd"``), in the same run.

Times are CPU seconds of the calling thread (``time.thread_time``; PyBullet DIRECT simulates in
that thread), so other processes on a shared machine do not inflate them; blocks of the two loops
alternate and the best block of each is kept.
A third measurement runs the default, training-like configuration (randomization, pushes, uniformly
random actions, resets included).

Run: ``python benchmarks/bench_push_env.py [--steps 100] [--repeat 5]``. Target (issue 6): at
least 100 agent steps/s per core (issue 13: with the damped robot) and an environment overhead of at most
20 % over bare stepping.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from adherent_lite.envs.push_recovery import ACTION_REPEAT, PushRecoveryEnv

_clock = time.thread_time  # CPU time of this thread: PyBullet DIRECT runs in it; robust to a shared machine


def _bare_block(env: PushRecoveryEnv, n_agent_steps: int) -> tuple[float, float]:
    """The bare loop on the env's own simulator: joint control + ``stepSimulation``; (total, inside stepSimulation)."""
    sim = env.sim
    p, cid, apply = sim.p, sim.client, sim.controller.apply
    ref, zero = env.state()[3], np.zeros(env.robot.n_joints)
    t_step = 0.0
    t0 = _clock()
    for _ in range(n_agent_steps):
        for _ in range(ACTION_REPEAT):
            apply(ref, zero)
            t1 = _clock()
            p.stepSimulation(physicsClientId=cid)
            t_step += _clock() - t1
    return _clock() - t0, t_step


def _env_block(env: PushRecoveryEnv, n_agent_steps: int) -> float:
    action = np.zeros(env.action_space.shape)
    t0 = _clock()
    for _ in range(n_agent_steps):
        env.step(action)
    return _clock() - t0


def _training_like(n_agent_steps: int, seed: int = 0, joint_control: str = "damped") -> tuple[float, int]:
    env = PushRecoveryEnv(joint_control=joint_control)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    resets = 0
    t0 = _clock()
    for _ in range(n_agent_steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
            resets += 1
    wall = _clock() - t0
    env.close()
    return n_agent_steps / wall, resets


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="agent steps per block")
    parser.add_argument("--repeat", type=int, default=5, help="blocks of each loop")
    args = parser.parse_args(argv)

    rates = {}
    for control in ("damped", "explicit_pd"):
        env = PushRecoveryEnv(pushes=False, randomize=False, joint_position_std=0.0, joint_velocity_std=0.0,
                              joint_control=control)
        env.reset(seed=0)
        for _ in range(25):  # land and settle: both loops then time a standing robot
            env.step(np.zeros(env.action_space.shape))
        bare, inside, ours = [], [], []
        for _ in range(args.repeat):
            wall, t_sim = _bare_block(env, args.steps)
            bare.append(wall)
            inside.append(t_sim)
            ours.append(_env_block(env, args.steps))
        standing = not env.measurements.links_in_contact
        env.close()
        rate_train, resets = _training_like(args.steps * args.repeat, joint_control=control)
        rates[control] = r = {"env": args.steps / min(ours), "bare": args.steps / min(bare),
                              "simulation": args.steps / min(inside), "training_like": rate_train}
        print(f"joint_control={control!r}: agent steps/s per core ({ACTION_REPEAT} physics steps each, "
              f"best of {args.repeat} x {args.steps}):")
        print(f"  env (standing, zero actions)      {r['env']:8.1f}")
        print(f"  bare loop: joint control + stepSimulation (peer) {r['bare']:8.1f}")
        print(f"  stepSimulation alone              {r['simulation']:8.1f}")
        print(f"  env, training-like (randomized, pushes, random actions, {resets} resets) {rate_train:8.1f}")
        print(f"  ratio env / bare = {r['env'] / r['bare']:.3f}  (overhead {100 * (r['bare'] / r['env'] - 1):.1f} %)")
        print(f"  robot still standing after the benchmark: {standing}")
    print(f"ratio damped / explicit PD (env, standing) = {rates['damped']['env'] / rates['explicit_pd']['env']:.3f}; "
          f"training-like = {rates['damped']['training_like'] / rates['explicit_pd']['training_like']:.3f}")
    return rates

if __name__ == "__main__":
    main()
