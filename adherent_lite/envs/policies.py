"""Push-recovery policies: the interface the evaluation protocols use, and the shipped-policy files.

**Interface.** Anything with ``predict(obs, deterministic=True) -> action`` is a policy here: ``obs``
a (62,) observation of :class:`~adherent_lite.envs.PushRecoveryEnv`, the result a (23,) action in
rad/s. ``adherent_lite.rl.PPO`` qualifies, and so do :class:`PushPolicy` (a trained actor loaded
from disk), :class:`ZeroPolicy` (keep every reference still: the bare PD, the baseline of the
evaluation plots), :class:`PostureReturnPolicy` (joints back to s_bar_0) and
:class:`GaussianActionNoise` (any policy plus exploration noise).

**Files** (written by :func:`save_push_policy`, read by :func:`load_pretrained_push_policy`, which
looks in ``data/push_recovery/`` by default)::

    push_recovery_policy.pt         torch.save of {"format": "adherent_lite.envs.push_policy/1",
                                    "obs_dim", "act_dim", "hidden", "activation", "action_mode",
                                    "action_low", "action_high", "policy": GaussianPolicy state_dict,
                                    "metadata": {...}}
    push_recovery_policy_obs.npz    observation statistics "mean", "var", "clip", "eps" (absent when
                                    the policy was trained without observation normalization)

The actor is :class:`adherent_lite.rl.policies.GaussianPolicy` (the 512-128 ReLU MLP of §4.2.2);
``deterministic=True`` uses its mean. A full ``adherent_lite.rl.PPO`` checkpoint is accepted too.

>>> ZeroPolicy().predict(np.zeros(62)).shape
(23,)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adherent_lite.budget import data_path
from adherent_lite.checks import as_rng
from adherent_lite.envs.observation import N_CONTROLLED, OBSERVATION_SIZE

POLICY_FILE = "push_recovery_policy.pt"
DATA_DIR = "push_recovery"
"""Folder of ``data/`` holding the shipped policy, its learning curves and checkpoint."""
OBS_STATS_SUFFIX = "_obs.npz"
FORMAT = "adherent_lite.envs.push_policy/1"
TRAIN_COMMAND = "adherent-lite train-push --out data/push_recovery"


def _check_obs(obs, dim: int = OBSERVATION_SIZE) -> tuple[np.ndarray, bool]:
    x = np.asarray(obs, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[-1] != dim:
        raise ValueError(f"obs must have shape ({dim},) or (N, {dim}); got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("obs must be finite")
    return x, x.ndim == 1


class ZeroPolicy:
    """Zero reference velocities: the PD keeps the joints where they are (no balance strategy)."""

    def __init__(self, act_dim: int = N_CONTROLLED):
        self.act_dim = int(act_dim)

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        x, single = _check_obs(obs)
        return np.zeros(self.act_dim) if single else np.zeros((x.shape[0], self.act_dim))


class PostureReturnPolicy:
    """Hand-made baseline: drive each controlled joint back to the postural s_bar_0, ``a = gain (s_bar_0 - s)``.

    ``s`` is read back from the normalized joint positions of the observation (Table 4.1); the result
    is clipped to the ±pi rad/s action bound. It shows that moving the joints "towards the nominal
    posture" is not a balance strategy: chapter 6 measures it falling sooner than zero action.
    """

    def __init__(self, gain: float = 2.0):
        from adherent_lite.checks import as_real
        from adherent_lite.envs.push_recovery import MAX_JOINT_VELOCITY, postural_configuration
        from adherent_lite.robots import icub

        self.gain = as_real(gain, "gain", 0.0)
        robot = icub()
        ctrl = robot.joint_indices("controlled")
        self._lower, self._upper = robot.lower_limits[ctrl], robot.upper_limits[ctrl]
        self.postural = postural_configuration(robot)[ctrl]
        self._bound = MAX_JOINT_VELOCITY

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        from adherent_lite.envs.observation import OBSERVATION_SLICES

        x, single = _check_obs(obs)
        o = np.atleast_2d(x)[:, OBSERVATION_SLICES["joint_positions"]]
        s = self._lower + 0.5 * (o + 1.0) * (self._upper - self._lower)
        a = np.clip(self.gain * (self.postural - s), -self._bound, self._bound)
        return a[0] if single else a


class GaussianActionNoise:
    """``policy`` plus zero-mean Gaussian noise of ``std`` rad/s on its actions (what PPO explores with).

    ``joints``: names of the controlled joints that get noise (default: all 23), e.g. only the legs,
    which close a kinematic chain through the ground in double support, or only the arms, which do not.
    Its generator runs on from one episode to the next (``stateful``), so parallel evaluations refuse it.
    """

    stateful = True

    def __init__(self, policy, std: float, seed: int = 0, joints=None):
        from adherent_lite.checks import as_real

        if not (hasattr(policy, "predict") and callable(policy.predict)):
            raise TypeError(f"policy must have a predict(obs, deterministic=True) method; got {type(policy).__name__}")
        self.policy, self.std = policy, as_real(std, "std", 0.0)
        self._mask = np.ones(N_CONTROLLED)
        if joints is not None:
            from adherent_lite.robots import icub

            robot = icub()
            controlled = [robot.joint_names[i] for i in robot.joint_indices("controlled")]
            joints = [joints] if isinstance(joints, str) else list(joints)
            unknown = [j for j in joints if j not in controlled]
            if unknown or not joints:
                raise ValueError(f"joints must be a non-empty list of controlled joints; unknown {unknown}; "
                                 f"controlled: {controlled}")
            self._mask = np.isin(controlled, joints).astype(float)
        self._rng = as_rng(seed)

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        a = np.asarray(self.policy.predict(obs, deterministic=True), dtype=np.float64)
        return a + self.std * self._mask * self._rng.standard_normal(a.shape)


class PushPolicy:
    """A trained Gaussian actor with its observation normalization, acting through ``predict``.

    ``actor`` is an :class:`adherent_lite.rl.policies.GaussianPolicy`; ``obs_stats`` None or a dict
    with ``mean``, ``var``, ``clip``, ``eps`` (normalized obs = clip((o - mean) / sqrt(var + eps))).
    Actions are mapped into [``action_low``, ``action_high``] by ``action_mode`` ("clip"/"squash").
    """

    def __init__(self, actor, action_low, action_high, action_mode: str = "clip", obs_stats: dict | None = None,
                 metadata: dict | None = None, seed: int = 0):
        import torch

        from adherent_lite.rl.policies import ACTION_MODES

        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}; got {action_mode!r}")
        self.actor = actor.eval()
        self.obs_dim, self.act_dim = int(actor.obs_dim), int(actor.act_dim)
        self.action_low = np.asarray(action_low, dtype=np.float64).reshape(self.act_dim)
        self.action_high = np.asarray(action_high, dtype=np.float64).reshape(self.act_dim)
        self.action_mode = action_mode
        self.obs_stats = None if obs_stats is None else {k: np.asarray(v, dtype=np.float64) for k, v in obs_stats.items()}
        self.metadata = dict(metadata or {})
        self._gen = torch.Generator().manual_seed(int(seed))

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_stats is None:
            return obs
        st = self.obs_stats
        return np.clip((obs - st["mean"]) / np.sqrt(st["var"] + st["eps"]), -st["clip"], st["clip"])

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        """Action(s) (23,) or (N, 23) for observation(s) (62,) or (N, 62)."""
        import torch

        from adherent_lite.rl.policies import to_env_action

        x, single = _check_obs(obs, self.obs_dim)
        xt = torch.as_tensor(self.normalize(np.atleast_2d(x)), dtype=torch.float32)
        with torch.no_grad():
            u = self.actor(xt)
            if not deterministic:
                u = u + self.actor.log_std.exp() * torch.randn(u.shape, generator=self._gen)
        a = to_env_action(u.numpy().astype(np.float64), self.action_low, self.action_high, self.action_mode)
        return a[0] if single else a


def _obs_path(path: Path) -> Path:
    return path.with_name(path.stem + OBS_STATS_SUFFIX)


def save_push_policy(path, actor, action_low, action_high, action_mode: str = "clip", obs_rms=None,
                     metadata: dict | None = None) -> Path:
    """Write ``actor`` (a GaussianPolicy) and optional ``obs_rms`` (a RunningMeanStd) in the format above.

    Use :func:`export_ppo` for an ``adherent_lite.rl.PPO``. Returns the ``.pt`` path.
    """
    import torch

    path = Path(path)
    if path.suffix != ".pt":
        raise ValueError(f"path must end with .pt; got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    hidden = [m.out_features for m in actor.mean_net if isinstance(m, torch.nn.Linear)][:-1]
    activation = next((name for name, cls in _activations().items()
                       if any(isinstance(m, cls) for m in actor.mean_net)), "relu")
    torch.save({"format": FORMAT, "obs_dim": int(actor.obs_dim), "act_dim": int(actor.act_dim),
                "hidden": hidden, "activation": activation, "action_mode": action_mode,
                "learn_std": bool(actor.learn_std),
                "action_low": torch.as_tensor(np.asarray(action_low, dtype=np.float64)),
                "action_high": torch.as_tensor(np.asarray(action_high, dtype=np.float64)),
                "policy": actor.state_dict(), "metadata": dict(metadata or {})}, path)
    obs_file = _obs_path(path)
    if obs_rms is not None:
        np.savez(obs_file, mean=obs_rms.mean, var=obs_rms.var, clip=obs_rms.clip, eps=obs_rms.eps)
    elif obs_file.exists():
        obs_file.unlink()
    return path


def export_ppo(ppo, path, metadata: dict | None = None) -> Path:
    """Write the actor and observation statistics of an ``adherent_lite.rl.PPO`` with :func:`save_push_policy`."""
    return save_push_policy(path, ppo.policy, ppo.rollouts.action_low, ppo.rollouts.action_high, ppo.config["action_mode"],
                            ppo.obs_rms, metadata)


def _activations():
    from adherent_lite.rl.policies import ACTIVATIONS

    return ACTIVATIONS


def _build_actor(obs_dim, act_dim, hidden, activation, learn_std, state_dict):
    from adherent_lite.rl.policies import GaussianPolicy

    actor = GaussianPolicy(int(obs_dim), int(act_dim), tuple(int(h) for h in hidden), activation,
                           learn_std=bool(learn_std))
    actor.load_state_dict(state_dict)
    return actor


def load_push_policy(path) -> PushPolicy:
    """Load a policy file written by :func:`save_push_policy` (or a full ``adherent_lite.rl.PPO`` checkpoint)."""
    import torch

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"policy file {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    fmt = state.get("format") if isinstance(state, dict) else None
    if fmt == FORMAT:
        actor = _build_actor(state["obs_dim"], state["act_dim"], state["hidden"], state["activation"],
                             state["learn_std"], state["policy"])
        obs_file = _obs_path(path)
        stats = dict(np.load(obs_file)) if obs_file.exists() else None
        return PushPolicy(actor, state["action_low"].numpy(), state["action_high"].numpy(), state["action_mode"],
                          stats, state["metadata"])
    if fmt == "adherent_lite.rl.PPO/1":
        c = state["config"]
        actor = _build_actor(state["obs_dim"], state["act_dim"], c["hidden"], c["activation"], c["learn_std"],
                             state["policy"])
        rms = state["obs_rms"]
        stats = None if rms is None else {k: np.asarray(rms[k], dtype=np.float64) for k in ("mean", "var", "clip", "eps")}
        from adherent_lite.envs.push_recovery import MAX_JOINT_VELOCITY

        bound = np.full(int(state["act_dim"]), MAX_JOINT_VELOCITY)
        return PushPolicy(actor, -bound, bound, c["action_mode"], stats,
                          {"num_timesteps": int(state["num_timesteps"])})
    raise ValueError(f"{path} is neither a push-policy file ({FORMAT}) nor an adherent_lite.rl.PPO checkpoint")


def load_pretrained_push_policy(path=None) -> PushPolicy:
    """The push-recovery policy shipped in ``data/push_recovery/`` (or the file at ``path``).

    Raises FileNotFoundError, naming the training command, when no trained policy is present.
    """
    if path is None:
        path = data_path(DATA_DIR, POLICY_FILE, must_exist=False)
        if not path.exists():
            raise FileNotFoundError(
                f"no trained push-recovery policy at {path}. Train one with `{TRAIN_COMMAND}` "
                "(Python: adherent_lite.envs.training.train_push_recovery) or pass path= to a policy "
                "file / PPO checkpoint; see data/README.md.")
    return load_push_policy(path)
