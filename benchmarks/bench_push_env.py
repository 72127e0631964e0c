"""Benchmark of the push-recovery environment (thesis §4.1) against bare PyBullet stepping.

Both loops simulate the same iCub v2.7 in the same PyBullet client, from the same standing state, at
the thesis rates (physics and PD at 1 kHz, 40 physics steps per agent step):

* **env**: ``PushRecoveryEnv.step(zeros)`` — reference integration, delay line, PD, pushes check,
  then the 62-D observation (pinocchio CoM / centroidal momentum / soles, contacts) and the 12
  reward terms with their info dicts;
* **bare**: the minimal loop any simulation of this robot at these rates needs — per physics step
  ``getJointStates`` -> PD torques -> ``setJointMotorControlArray(TORQUE_CONTROL)`` ->
  ``stepSimulation``, nothing else. The time spent inside ``stepSimulation`` alone is reported too.

Times are CPU seconds of the calling thread (``time.thread_time``; PyBullet DIRECT simulates in
that thread), so other processes on a shared machine do not inflate them; blocks of the two loops
alternate and the best block of each is kept.
A third measurement runs the default, training-like configuration (randomization, pushes, uniformly
random actions, resets included).

Run: ``python benchmarks/bench_push_env.py [--steps 100] [--repeat 5]``. Target (issue 6): at
least 100 agent steps/s per core and an environment overhead of at most 20 % over bare stepping.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from adherent_lite.envs.push_recovery import ACTION_REPEAT, PushRecoveryEnv

_clock = time.thread_time  # CPU time of this thread: PyBullet DIRECT runs in it; robust to a shared machine


def _bare_block(env: PushRecoveryEnv, n_agent_steps: int) -> tuple[float, float]:
    """Run the bare PD loop on the env's own client; returns (wall time, time inside stepSimulation)."""
    p, cid, body = env._p, env._client, env._body
    joints, kp, kd = env._pb_joint, env._kp, env._kd
    n = len(joints)
    ref = env._s_ref.copy()
    zero = np.zeros(n)
    t_step = 0.0
    t0 = _clock()
    for _ in range(n_agent_steps):
        for _ in range(ACTION_REPEAT):
            states = p.getJointStates(body, joints, physicsClientId=cid)
            q = np.array([x[0] for x in states])
            v = np.array([x[1] for x in states])
            tau = kp * (ref - q) + kd * (zero - v)
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=tau, physicsClientId=cid)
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


def _training_like(n_agent_steps: int, seed: int = 0) -> tuple[float, int]:
    env = PushRecoveryEnv()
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

    env = PushRecoveryEnv(pushes=False, randomize=False, joint_position_std=0.0, joint_velocity_std=0.0)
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
    rate_bare = args.steps / min(bare)
    rate_sim = args.steps / min(inside)
    rate_env = args.steps / min(ours)
    rate_train, resets = _training_like(args.steps * args.repeat)

    print(f"agent steps/s per core ({ACTION_REPEAT} physics steps each, best of {args.repeat} x {args.steps}):")
    print(f"  env (standing, zero actions)      {rate_env:8.1f}")
    print(f"  bare PyBullet PD loop (peer)      {rate_bare:8.1f}")
    print(f"  stepSimulation alone              {rate_sim:8.1f}")
    print(f"  env, training-like (randomized, pushes, random actions, {resets} resets) {rate_train:8.1f}")
    print(f"ratio env / bare = {rate_env / rate_bare:.3f}  (overhead {100 * (rate_bare / rate_env - 1):.1f} %)")
    print(f"ratio env / stepSimulation alone = {rate_env / rate_sim:.3f}")
    print(f"robot still standing after the benchmark: {standing}")
    return {"env": rate_env, "bare": rate_bare, "simulation": rate_sim, "training_like": rate_train}


if __name__ == "__main__":
    main()
