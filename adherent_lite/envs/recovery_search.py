"""Is a push recoverable at all? Searching the simulator itself for a recovering motion (ours, not in the thesis).

A trained policy only shows what its training found. To tell a hard push from an impossible one, this
module searches the reference-velocity sequences of the push-recovery action space directly, with the
environment's own simulator as a perfect model (:meth:`PushRecoveryEnv.save_state` /
:meth:`~PushRecoveryEnv.restore_state`: every candidate future starts from the same instant).

* The search is the **cross-entropy method** (CEM; Rubinstein 1999, de Boer et al. 2005): sample
  candidate sequences from a diagonal Gaussian, keep the best ``elites``, refit mean and standard
  deviation to them (with smoothing), repeat. A candidate is a piecewise-linear sequence of the 23
  reference velocities with a knot every ``knot_steps`` agent steps, clipped to the ±pi rad/s bound
  of §4.2.1; after the ``horizon`` the velocities are zero (the joint references are held).
* A candidate's **score** is the time (s) the robot stays up, counted from the search's start until
  ``horizon + tail`` s; a candidate still up at the end adds ``1 - min(|v_CoM|, 1 m/s)``, so among
  survivors the calmer ends win (score > ``horizon + tail`` means it stood).
* :func:`search_recovery` plans once, open loop, from the instant the push starts (it knows the push
  and the state exactly); :func:`receding_horizon_recovery` replans every ``replan_steps`` from the
  state actually reached (a sampling-based model-predictive controller with a perfect model).

Both run the §4.3.3 planar-push protocol (exact postural unless ``joint_noise_deg``, friction
``friction``, success = no link but the feet on the ground ``check_time - push_time`` s after the
push); until the push a posture-return controller holds the robot (:mod:`adherent_lite.envs.push_protocol`,
which also replays what they found). They are slow (each candidate is a simulated future) and meant
as measurements, not policies.

>>> r = search_recovery(60.0, 0.0, settings=CEMSettings(population=2, elites=1, iterations=1, horizon=0.2),
...                     push_time=0.1, check_time=0.6, tail=0.2)
>>> bool(r.success), r.actions.shape
(True, (5, 23))
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_count, as_positive, as_real, as_rng
from adherent_lite.envs.config import AGENT_DT, MAX_JOINT_VELOCITY
from adherent_lite.envs.evaluation import as_policy
from adherent_lite.envs.observation import N_CONTROLLED
from adherent_lite.envs.policies import PostureReturnPolicy
from adherent_lite.envs.push_protocol import PRE_PUSH_GAIN, ProtocolTrace, RecoverySearchResult, onset_env, run_out


@dataclass(frozen=True)
class CEMSettings:
    """Cross-entropy search settings; times in s, velocities in rad/s."""

    population: int = 32
    elites: int = 6
    iterations: int = 20
    horizon: float = 1.6
    knot_steps: int = 4
    initial_std: float = 1.0
    min_std: float = 0.05
    smoothing: float = 0.4
    """Weight of the elites' fit in each update (the rest keeps the previous mean and std)."""
    robust_draws: int = 1
    """Futures per candidate: the plan itself, then with N(0, ``robust_noise``) rad/s on its actions (the
    same draws for every candidate of an iteration); the candidate scores its worst future."""
    robust_noise: float = 0.0
    posture_scale: float = 0.0
    """If > 0, a future that stood also gains ``1 - min(|s - s_bar_0| / posture_scale, 1)`` (rad, the 23
    controlled joints at its end): among survivors, those that end nearer the postural win."""

    def __post_init__(self):
        as_count(self.population, "population", minimum=2)
        as_count(self.elites, "elites")
        as_count(self.iterations, "iterations")
        as_count(self.knot_steps, "knot_steps")
        if self.elites > self.population:
            raise ValueError(f"elites ({self.elites}) must be <= population ({self.population})")
        as_positive(self.horizon, "horizon")
        as_positive(self.initial_std, "initial_std")
        as_positive(self.min_std, "min_std", allow_zero=True)
        as_real(self.smoothing, "smoothing", low=0.0, high=1.0)
        as_count(self.robust_draws, "robust_draws")
        as_positive(self.robust_noise, "robust_noise", allow_zero=True)
        as_positive(self.posture_scale, "posture_scale", allow_zero=True)
        if self.horizon_steps < 1:
            raise ValueError(f"horizon must be at least one agent step ({AGENT_DT} s); got {self.horizon}")

    @property
    def horizon_steps(self) -> int:
        return int(round(self.horizon / AGENT_DT))

    @property
    def knots(self) -> int:
        return -(-self.horizon_steps // self.knot_steps) + 1


def knot_actions(knots: np.ndarray, steps: int, knot_steps: int) -> np.ndarray:
    """Piecewise-linear reference velocities (steps, 23) through ``knots`` (K, 23) spaced ``knot_steps`` apart."""
    knots = np.asarray(knots, float)
    if knots.ndim != 2 or knots.shape[1] != N_CONTROLLED or not np.all(np.isfinite(knots)):
        raise ValueError(f"knots must be a finite array of shape (K, {N_CONTROLLED}); got {knots.shape}")
    if (knots.shape[0] - 1) * knot_steps < steps - 1:
        raise ValueError(f"{knots.shape[0]} knots {knot_steps} steps apart do not cover {steps} steps")
    u = np.arange(steps) / knot_steps
    k = np.minimum(u.astype(int), max(knots.shape[0] - 2, 0))
    w = (u - k)[:, None]
    upper = knots[np.minimum(k + 1, knots.shape[0] - 1)]
    return np.clip((1 - w) * knots[k] + w * upper, -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)


def score_future(env, actions: np.ndarray, until_steps: int, hold=None, obs=None,
                 posture_scale: float = 0.0) -> tuple[float, bool]:
    """Play ``actions`` then ``hold`` from the env's current state for ``until_steps`` agent steps.

    ``hold``: what acts after the actions, a policy (``predict(obs) -> action``) fed from ``obs``, the
    observation of the current state; None: zero velocities (the references are held).
    Returns ``(score, stood)``: the time (s) the robot stayed up, plus ``1 - min(|v_CoM|, 1)`` if it
    stood, plus ``1 - min(|s - s_bar_0| / posture_scale, 1)`` then if ``posture_scale`` > 0.
    """
    act = None if hold is None else as_policy(hold)
    if act is not None and obs is None:
        raise ValueError("a hold policy needs obs, the observation of the env's current state")
    zero = np.zeros(N_CONTROLLED)
    for k in range(until_steps):
        a = actions[k] if k < len(actions) else zero if act is None else act(obs)
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated:
            return (k + 1) * AGENT_DT, False
        if truncated:
            break
    m = env.measurements
    score = until_steps * AGENT_DT + 1.0 - min(float(np.linalg.norm(m.com_velocity)), 1.0)
    if posture_scale > 0:
        score += 1.0 - min(float(np.linalg.norm(m.joint_positions - m.postural)) / posture_scale, 1.0)
    return score, True


@dataclass
class CEMResult:
    """The best candidate of one search and how the population improved."""

    knots: np.ndarray  # (K, 23)
    score: float
    stood: bool
    best_scores: list = field(default_factory=list)  # per iteration
    median_scores: list = field(default_factory=list)
    survivors: list = field(default_factory=list)  # candidates that stood, per iteration
    rollouts: int = 0


def cem_search(env, settings: CEMSettings, until_steps: int, rng: np.random.Generator,
               mean: np.ndarray | None = None, extra_iterations: int = 0, hold=None) -> CEMResult:
    """CEM from the env's current instant (restored before every candidate); the env ends there too.

    ``mean`` (K, 23) warm-starts the search (default zeros); the first candidate of each iteration is
    the current mean. ``until_steps`` agent steps are scored per candidate, ``hold`` acting after the
    plan (:func:`score_future`). After ``settings.iterations``, up to ``extra_iterations`` more run
    while no candidate has stood.
    """
    st, K, T = settings, settings.knots, settings.horizon_steps
    mean = np.zeros((K, N_CONTROLLED)) if mean is None else np.array(mean, float)
    std = np.full_like(mean, st.initial_std)
    snapshot = env.save_state()
    result = CEMResult(mean.copy(), -np.inf, False)
    try:
        for it in range(st.iterations + as_count(extra_iterations, "extra_iterations", minimum=0)):
            if it >= st.iterations and result.stood:
                break
            samples = np.clip(mean + std * rng.standard_normal((st.population, *mean.shape)),
                              -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)
            samples[0] = mean
            scores, stood = np.empty(st.population), np.zeros(st.population, bool)
            draws = [0.0] + [st.robust_noise * rng.standard_normal((T, N_CONTROLLED)) for _ in range(st.robust_draws - 1)]
            for i, x in enumerate(samples):
                plan = knot_actions(x, T, st.knot_steps)
                futures = []
                for d in draws:
                    obs = env.restore_state(snapshot)
                    futures.append(score_future(env, np.clip(plan + d, -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY),
                                                until_steps, hold, obs, st.posture_scale))
                scores[i], stood[i] = min(futures)
            result.rollouts += st.population * st.robust_draws
            order = np.argsort(-scores, kind="stable")
            if scores[order[0]] > result.score:
                result.knots, result.score, result.stood = samples[order[0]].copy(), float(scores[order[0]]), bool(stood[order[0]])
            result.best_scores.append(float(scores[order[0]]))
            result.median_scores.append(float(np.median(scores)))
            result.survivors.append(int(stood.sum()))
            elite = samples[order[:st.elites]]
            a = st.smoothing
            mean = a * elite.mean(axis=0) + (1 - a) * mean
            std = np.maximum(a * elite.std(axis=0) + (1 - a) * std, st.min_std)
    finally:
        env.restore_state(snapshot)
        env.discard_state(snapshot)
    return result


def replanned_segments(env, settings: CEMSettings, until_steps: int, rng: np.random.Generator, replan_steps: int,
                       persist_iterations: int = 0, hold=None):
    """Receding horizon: yield ``(search, plan)`` for the env's current state, forever.

    Each search is :func:`cem_search` (``persist_iterations`` more while nothing stood, ``hold`` after
    the plan), warm-started with the previous best plan shifted by ``replan_steps``; ``plan`` is its
    best plan, ``(settings.horizon_steps, 23)`` actions. The caller executes its first
    ``replan_steps`` (or others) before asking for the next one.
    """
    replan_steps = as_count(replan_steps, "replan_steps")
    if replan_steps % settings.knot_steps:
        raise ValueError(f"replan_steps ({replan_steps}) must be a multiple of knot_steps ({settings.knot_steps})")
    persist_iterations = as_count(persist_iterations, "persist_iterations", minimum=0)
    shift = replan_steps // settings.knot_steps

    def segments():
        mean = None
        while True:
            res = cem_search(env, settings, until_steps, rng, mean=mean, extra_iterations=persist_iterations, hold=hold)
            yield res, knot_actions(res.knots, settings.horizon_steps, settings.knot_steps)
            mean = np.vstack([res.knots[shift:], np.zeros((shift, N_CONTROLLED))])

    return segments()


def search_recovery(magnitude: float, angle: float, settings: CEMSettings = CEMSettings(), tail: float = 1.0,
                    friction: float = 1.0, joint_noise_deg: float = 0.0, push_time: float = 3.0,
                    check_time: float = 7.0, duration: float = 0.2, seed: int = 0) -> RecoverySearchResult:
    """One open-loop CEM plan from the onset of a ``magnitude`` N push towards ``angle`` rad (0 = forward).

    Candidates are scored over ``settings.horizon + tail`` s; the best is replayed to ``check_time``.
    """
    tail = as_positive(tail, "tail", allow_zero=True)
    rng = as_rng(seed)
    env, magnitude, angle, obs = onset_env(magnitude, angle, friction, joint_noise_deg, push_time, check_time, duration, seed)
    try:
        until = settings.horizon_steps + int(round(tail / AGENT_DT))
        res = cem_search(env, settings, until, rng)
        actions = knot_actions(res.knots, settings.horizon_steps, settings.knot_steps)
        trace = ProtocolTrace(obs)
        success, fall_time = run_out(env, actions, trace)
    finally:
        env.close()
    return RecoverySearchResult(magnitude, angle, success, fall_time, actions, res.rollouts, [res], *trace.arrays(), actions)


def receding_horizon_recovery(magnitude: float, angle: float, settings: CEMSettings = CEMSettings(iterations=3),
                              replan_steps: int = 4, control_time: float = 2.0, tail: float = 1.0,
                              persist_iterations: int = 0, executor=None, executor_probability: float = 1.0,
                              reaction_steps: int = 0, action_noise: float = 0.0,
                              friction: float = 1.0, joint_noise_deg: float = 0.0, push_time: float = 3.0,
                              check_time: float = 7.0, duration: float = 0.2, seed: int = 0) -> RecoverySearchResult:
    """Sampling-based MPC with the simulator as its model, from the onset of a planar push.

    Every ``replan_steps`` agent steps during ``control_time`` s after the onset, a CEM search
    (warm-started with the previous plan shifted by ``replan_steps``) plans ``settings.horizon`` s
    scored over ``horizon + tail``; the first ``replan_steps`` of its best plan are executed. Then the
    references are held until ``check_time``. ``persist_iterations``: up to that many more CEM
    iterations in a replan where no candidate has stood yet.

    ``executor`` (a policy: ``predict(obs) -> action``, or a callable): in each replan segment it acts
    instead of the plan with probability ``executor_probability``, while the plan's actions are kept
    as ``planned`` (the labels of DAgger, Ross et al. 2011: the teacher's answer in the student's states).

    Two robustness checks: for the first ``reaction_steps`` agent steps after the onset the
    pre-push hold controller acts and no search runs (a policy sees a push only once it has moved the
    robot), and ``action_noise`` (rad/s) is the std of Gaussian noise on every executed action, so
    that each replan starts from a state its previous plan did not foresee.
    """
    control_steps = int(round(as_positive(control_time, "control_time") / AGENT_DT))
    tail = as_positive(tail, "tail", allow_zero=True)
    rng = as_rng(seed)
    act = None if executor is None else as_policy(executor)
    executor_probability = as_real(executor_probability, "executor_probability", low=0.0, high=1.0)
    reaction_steps = as_count(reaction_steps, "reaction_steps", minimum=0)
    noise = as_positive(action_noise, "action_noise", allow_zero=True)
    noise_rng = np.random.default_rng(rng.integers(2**63)) if noise else None
    env, magnitude, angle, obs = onset_env(magnitude, angle, friction, joint_noise_deg, push_time, check_time, duration, seed)
    until = settings.horizon_steps + int(round(tail / AGENT_DT))
    executed, planned, searches, trace = [], [], [], ProtocolTrace(obs)
    outcome = None  # (success, fall_time) once the episode has ended
    hold = PostureReturnPolicy(PRE_PUSH_GAIN)

    def execute(a, p):
        if noise:
            a = np.clip(a + noise * noise_rng.standard_normal(N_CONTROLLED), -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)
        executed.append(a)
        planned.append(p)
        _, _, terminated, truncated, info = trace.step(env, a)
        return (not terminated, info["time"] if terminated else None) if terminated or truncated else None

    try:
        segments = replanned_segments(env, settings, until, rng, replan_steps, persist_iterations)
        while outcome is None and len(executed) < min(reaction_steps, control_steps):
            a = hold.predict(trace.obs[-1])
            outcome = execute(a, a)
        while outcome is None and len(executed) < control_steps:
            res, plan = next(segments)
            searches.append(res)
            student = act is not None and rng.random() < executor_probability
            for p in plan[:min(replan_steps, control_steps - len(executed))]:
                a = np.clip(np.asarray(act(trace.obs[-1]), float), -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY) if student else p
                outcome = execute(a, p)
                if outcome is not None:
                    break
        success, fall_time = outcome or run_out(env, np.zeros((0, N_CONTROLLED)), trace)
    finally:
        env.close()
    return RecoverySearchResult(magnitude, angle, success, fall_time, np.array(executed),
                                sum(x.rollouts for x in searches), searches, *trace.arrays(), np.array(planned))
