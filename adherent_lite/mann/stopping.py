"""Does the MANN generator stop when the stick is released (thesis §5.4.1, Fig. 5.10), and why not.

Taught in ``book/08_mann.ipynb``.

* :func:`stop_test` / :func:`stop_metrics` — walk, release the stick, and measure how long the base
  takes to come to rest, how far it drifts, how many steps it takes after the release and how often
  the stop detection of §5.4.1 fires.
* :func:`input_swap` — which inputs drive the prediction: rows of one kind (e.g. standing) with one
  group of inputs (past path, desired future path, joint state) taken from rows of another kind
  (e.g. walking), and how much the predicted joint speed and future path move.

**Stop detection: which y** (measured; ``stop_threshold`` changes τ_stop). The thesis compares
consecutive outputs y_i of Eq. (5.4.2) (the ADHERENT code compares consecutive z-scored inputs).
We compare them in the units of Eq. (5.4.2), not z-scored (our earlier reading): the z-score
weighs every output alike, so jitter in outputs that barely vary in the data (future facing
directions with std 0.003–0.02, wrists with std 1e-6) keeps ‖Δy‖ above 0.05 while the robot is
still. On the test split of the shipped model's dataset, consecutive frames: where the robot is
still (base < 0.05 m/s now and over its next second, every |ṡ| < 0.1 rad/s; 616 frames), the
network's one-step predictions fire in 100 % of the frames in these units and in 69 % z-scored
(the data's own outputs: 99 % and 36 %); while walking (> 0.25 m/s, 14 120 frames) and turning
(|ḃ| > 0.3 rad/s, 1 060 frames) never, in either; while walking slowly (0.05–0.25 m/s, 17 027
frames) in 1 % of the frames in these units (166, median speed 0.06 m/s: coming to a stop) and
never z-scored. In the loop, with the shipped (partially trained) model on "stand 1 s, walk forward
4 s, stop 4 s, stick released with facing (0, 1) 3 s (a stop request: ϑ = 0, §5.4.2), stop 3 s",
it fires in 13 of the 60 frames of the first standing second (z-scored it would in 2), never
while walking (‖Δy‖ ≥ 0.12; z-scored ≥ 0.42) and never in the later stop phases (‖Δy‖ ≥ 0.11):
that model does not settle after a stop — it keeps stepping, ~0.2 m/s net forward (0.9 m in the
4 s stop) — nor from rest (told to stand for 10 s it walks 2 m backwards), and the last of the 13
frames already has the base shuffling (0.18 m/s over 1/6 s). In a longer script (walking with
steering, sideways, backwards, slowly, with stops) it fired once while moving: one frame of a
commanded steering walk at 0.13 m/s (‖Δy‖ 0.042); z-scored never.

**Why a one-step model does not stop, and what made ours stop** (measured; the notes chapter 8
cites). The one-step model here is the upright model trained as the thesis trains (``mann.train``,
10 epochs on ``mocap.synth`` version 1 data); the fixes were tried on version 2 data (3–6 s stops,
5 % of the 2 s windows still; version 1 had fewer than 0.01 %).

* :func:`input_swap` on held-out standing frames: given the joint state of walking frames, the
  one-step network predicts a joint speed of 4.9 rad/s (walking frames: 5.7, standing: 0.18);
  given their desired future path, 0.58 rad/s. At 60 Hz the next posture follows from s_{i−1},
  ṡ_{i−1}, so one-step training never needs the desired path to predict the joints.
* But that is one step. :func:`recorded_stops` runs the network through four stops of a recorded
  clip (version 2, forward, seed 0), from 1.5 s before each to its end. With the recorded past
  and future path and only the joint state fed back, the one-step model comes nearly to rest:
  0.28–0.56 rad/s over the stop's last second (the recording: 0.01). In the generator, with the
  same future but its own past path (the base it generates), it keeps stepping: 3.0–3.7 rad/s,
  the base at 0.24–0.27 m/s. So the **generated past path** keeps the gait going: the past half
  of the window still says "walking" for 0.8 s after a stop request, and a network that never saw
  its own slightly-off past continues it.
* The one-frame offset between the generator's window (centred on the frame of s_{i−1}) and the
  features' (one frame later) is not the cause: moving the recorded past window one frame back
  changes the one-step joint prediction by 0.02° on average (its one-step error: 0.45°).
* Tried before, none of which stopped (drift over the 6 s after the release, :func:`stop_test`):
  the thesis' recipe on version 2 data (0.26–1.0 m); residual joint outputs (``mann.model``: the
  posture drifted until the knees folded to −120°); noise on the joint state or on the joint
  velocities (``mann.train``: 0.03 m from rest at one epoch, 1.3 m two epochs later); aggregating
  generated inputs labelled with the recording's outputs (DAgger-like; models that would not walk
  or would not stop: labels at another gait phase contradict each other); **open-loop rollout
  fine-tuning** (:mod:`adherent_lite.mann.rollout`: the joint state fed back, the path recorded;
  800 updates): better with the recorded path (0.14–0.24 rad/s) and worse in the generator
  (58–98 chattering footsteps in 6 s, 1.5–5.6 m of drift).
* **Closed-loop rollout fine-tuning** (:mod:`adherent_lite.mann.closed_loop`: the generator in the
  loop, its own past path and blended future, 0.5 s sequences) made it stop: after 600 updates
  through the generator (lr 1e-4) the same four recorded stops end at 0.15–0.44 rad/s and the
  base at 0.01–0.03 m/s, and :func:`stop_test` drifts 0.06–0.18 m with 2–5 steps after the
  release. At that learning rate the behaviour swings between checkpoints (at 1000 updates it
  chattered after backward and sideways walking again), so the shipped model adds stages at lr
  2e-5, the last with 1 s sequences (T = 60), each picked among its checkpoints (every 100
  updates) by :func:`stop_test` and the chapter-9 walks (``data/README.md``). The 1 s sequences
  made the stop complete: after forward and backward walking the base is at rest (2 cm/s rule)
  3.4–3.5 s after the release, 2 steps, 0.12–0.15 m of drift. A fifth stage adds the soles'
  placement error to the loss (:mod:`adherent_lite.mann.closed_loop`, for the side-stepping):
  standing from rest it no longer moves, and after walking it drifts 0.08–0.17 m with 2–3 steps.
  A sixth adds the base displacement error the support sole implies (weight 0.5, the drift term of
  :mod:`adherent_lite.mann.closed_loop`): from rest it still does not move; after forward,
  backward and left walking it drifts 0.19, 0.09 and 0.06 m with 3, 2 and 0 steps and is at rest
  within 2.9 s.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array, as_positive, as_real
from adherent_lite.mann.evaluation import footsteps, generate


SETTLED_SPEED = 0.02
"""Base ground speed [m/s] below which :func:`stop_test` calls the robot at rest (averaged over
0.25 s; the generated base is kinematic, so a standing robot's base is still to numerical noise)."""


def stop_test(model, walk=(1.0, 0.0), walk_seconds: float = 4.0, stop_seconds: float = 6.0, robot=None,
              **generator_options) -> dict:
    """Stand 1 s, walk with motion direction ``walk`` for ``walk_seconds``, then release the stick
    ((0, 0), facing forward) for ``stop_seconds``; :func:`stop_metrics` of the result, plus its
    ``generator``. ``walk_seconds=0`` tests standing from rest."""
    walk_seconds = as_positive(walk_seconds, "walk_seconds", allow_zero=True)
    stop_seconds = as_real(stop_seconds, "stop_seconds", low=1.0)
    release = 1.0 + walk_seconds
    script = [(0.0, (0.0, 0.0), (1.0, 0.0))] + ([(1.0, walk, (1.0, 0.0))] if walk_seconds > 0 else [])
    script.append((release, (0.0, 0.0), (1.0, 0.0)))
    gen = generate(model, script, release + stop_seconds, robot=robot, **generator_options)
    return {**stop_metrics(gen.trajectory(), release, gen.robot), "generator": gen}


def stop_metrics(trajectory, release: float, robot=None) -> dict:
    """How a generated (or any 60 Hz) trajectory comes to rest after the stick is released at time
    ``release`` [s] (at least 1 s before its end): ``settle_s`` (time after the release until the
    base's 0.25 s mean ground speed stays below :data:`SETTLED_SPEED` to the end; NaN when it never
    does), ``drift_m`` (ground distance from the release to the end), ``final_speed`` (mean ground
    speed over the last second [m/s]), ``steps_after`` (:func:`footsteps` after the release),
    ``stopped_fraction`` (share of the last second's frames with the stop detection on, from
    ``trajectory.metadata["stopped"]``; NaN without it) and ``walked_m`` (ground distance from 1 s to
    the release)."""
    from adherent_lite.mann.features import FPS

    xy = np.asarray(trajectory.base_positions)[:, :2]
    k0 = int(round(as_positive(release, "release") * FPS))
    if k0 + FPS >= len(xy):
        raise ValueError(f"release ({release} s) must be at least 1 s before the end of the trajectory "
                         f"({(len(xy) - 1) / FPS:.2f} s)")
    window = FPS // 4
    speed = np.hypot(*(xy[window:] - xy[:-window]).T) * FPS / window  # mean speed of the 0.25 s ending at a frame
    after = speed[k0 - window:]  # windows ending at the release and later
    moving = np.flatnonzero(after >= SETTLED_SPEED)
    if len(moving) == 0:
        settle = 0.0
    elif moving[-1] == len(after) - 1:
        settle = float("nan")
    else:
        settle = (moving[-1] + 1) / FPS
    stopped = trajectory.metadata.get("stopped") if trajectory.metadata else None
    return {"settle_s": settle, "drift_m": float(np.hypot(*(xy[-1] - xy[k0]))),
            "final_speed": float(np.hypot(*(xy[-1] - xy[-1 - FPS]))),
            "steps_after": int(np.sum(footsteps(trajectory, robot).times > release)),
            "stopped_fraction": float("nan") if stopped is None else float(np.mean(np.asarray(stopped, bool)[-FPS:])),
            "walked_m": float(np.hypot(*(xy[k0] - xy[min(FPS, k0)])))}


SWAP_GROUPS = ("past path", "future path", "joint state")
"""Input groups of :func:`input_swap`: the P, D, V points of the window up to the current one; the
points after it and the path length l (the desired future the joystick sets); s_{i−1} and ṡ_{i−1}."""


def _swap_columns(layout) -> dict[str, np.ndarray]:
    from adherent_lite.mann.features import CURRENT

    past, future = [], []
    for block in ("P", "D", "V"):
        cols = np.arange(layout.x[block].start, layout.x[block].stop).reshape(2, -1)  # [axis, point]
        past += cols[:, :CURRENT + 1].ravel().tolist()
        future += cols[:, CURRENT + 1:].ravel().tolist()
    future += list(range(layout.x["l"].start, layout.x["l"].stop))
    joints = list(range(layout.x["s_prev"].start, layout.x["s_dot_prev"].stop))
    return dict(zip(SWAP_GROUPS, (np.array(past), np.array(future), np.array(joints))))


def input_swap(model, X_base, X_donor) -> dict:
    """For paired rows of physical inputs X_base and X_donor (N, input_size), the mean predicted
    joint speed ‖ṡ_i‖ [rad/s] and mean distance of the last predicted future path point [m]: of the
    base rows, of the donor rows, and of the base rows with each of :data:`SWAP_GROUPS` taken from
    the donor rows. E.g. standing rows with the joint state of walking rows: if the joint speed
    jumps to walking's while the future path stays still, the joint state, not the desired path,
    drives the joints. Returns ``{"base": (speed, path), "donor": ..., "<group>": ...}``."""
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT

    layout = HEAD_LAYOUT if model.input_size == HEAD_LAYOUT.input_size else LAYOUT
    X_base = as_array(X_base, ("n", layout.input_size), "X_base")
    X_donor = as_array(X_donor, X_base.shape, "X_donor")

    def response(X):
        Y = model.predict(X)
        path = layout.points(Y[:, layout.y["P"]])[:, -1]
        return float(np.linalg.norm(Y[:, layout.y["s_dot"]], axis=1).mean()), float(np.hypot(*path.T).mean())

    out = {"base": response(X_base), "donor": response(X_donor)}
    for group, cols in _swap_columns(layout).items():
        X = X_base.copy()
        X[:, cols] = X_donor[:, cols]
        out[group] = response(X)
    return out


def recorded_stops(model, trajectory, min_seconds: float = 2.5, lead_seconds: float = 1.5, max_stops: int = 4,
                   robot=None) -> list[dict]:
    """Which fed-back input keeps the gait going: the network through the stops of a recorded clip,
    two ways. Stops are runs of at least ``min_seconds`` where the features' current ground speed
    is below 1 cm/s (the first ``max_stops`` that leave ``lead_seconds`` of walking before them);
    each is run from ``lead_seconds`` before it to its end:

    * ``"recorded path"``: the features' own inputs (past and future path of the recording), only
      the joint state fed back from the network's previous output (what one-step training never
      shows it);
    * ``"generator"``: :meth:`~adherent_lite.mann.generator.TrajectoryGenerator.from_recording` at
      the run's first frame, given the clip's own future path as u (its past path is then the one
      it generates, its future blended with its own prediction).

    Returns per stop: ``seconds`` (its length), the mean joint speed ‖ṡ‖ [rad/s] over its last second
    for the recording (``recorded``) and both runs, and the generator's base ground speed over that
    second [m/s] (``generator_base_speed``)."""
    from adherent_lite.mann.features import CURRENT, FPS, LAYOUT, build_features, feature_frames
    from adherent_lite.mann.generator import TrajectoryGenerator
    from adherent_lite.mann.joystick import DesiredTrajectory

    if model.input_size != LAYOUT.input_size:
        raise ValueError(f"recorded_stops needs an upright MANN ({LAYOUT.input_size} inputs); got {model.input_size}")
    min_seconds = as_positive(min_seconds, "min_seconds")
    lead = int(round(as_positive(lead_seconds, "lead_seconds") * FPS))
    X, Y = build_features(trajectory, robot)
    frames = feature_frames(trajectory.n_frames)
    still = np.hypot(*LAYOUT.points(X[:, LAYOUT.x["V"]])[:, CURRENT].T) < 0.01
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(int), [0]])))
    edges[-1] = min(edges[-1], len(X) - 1)  # a stop to the clip's end: its last frame has no next input
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_seconds * FPS and a > lead]
    s, s_dot = LAYOUT.x["s_prev"], LAYOUT.x["s_dot_prev"]
    out = []
    for a, b in runs[:max(int(max_stops), 0)]:
        start = a - lead
        x, speeds = X[start].copy(), []
        for k in range(start, b):
            y = model.predict(x)
            speeds.append(np.linalg.norm(y[LAYOUT.y["s_dot"]]))
            x = X[k + 1].copy()
            x[s], x[s_dot] = y[LAYOUT.y["s"]], y[LAYOUT.y["s_dot"]]
        gen = TrajectoryGenerator.from_recording(model, trajectory, frames[start], robot=robot)
        for k in range(start + 1, b + 1):
            P, D, V = (LAYOUT.points(X[k, LAYOUT.x[blk]])[CURRENT + 1:] for blk in ("P", "D", "V"))
            gen.step(desired=DesiredTrajectory(P, D, V, 0.0, False))
        g = gen.trajectory()
        xy = g.base_positions[:, :2]
        out.append({"seconds": float((b - a) / FPS),
                    "recorded": float(np.linalg.norm(Y[b - FPS:b, LAYOUT.y["s_dot"]], axis=1).mean()),
                    "recorded path": float(np.mean(speeds[-FPS:])),
                    "generator": float(np.linalg.norm(g.joint_velocities[-FPS:], axis=1).mean()),
                    "generator_base_speed": float(np.hypot(*(xy[-1] - xy[-1 - FPS])))})
    return out
