"""Plots of push-recovery training logs and evaluations (thesis Figs. 4.2, 4.3, 4.5 and 4.6 analogues).

* :func:`read_progress` — a training ``progress.csv`` (written by :meth:`adherent_lite.rl.PPO.learn`)
  as numeric columns;
* :func:`reward_components_per_step` — the per-step mean of each weighted reward term, the quantity
  of Fig. 4.3 (it tops out at the term's weight of Table 4.2);
* :func:`plot_learning_curves` (Fig. 4.2), :func:`plot_reward_components` (Fig. 4.3),
  :func:`plot_success_map` (Fig. 4.5), :func:`plot_time_standing` (a polar companion of Fig. 4.5) and
  :func:`plot_consecutive_pushes` (Fig. 4.6), each drawing on given matplotlib axes (or new ones) and
  returning them.

>>> import io
>>> p = read_progress(io.StringIO("timesteps,ep_length_mean,reward_terms/postural\\n10,5,20\\n20,4,\\n"))
>>> p["timesteps"].tolist(), reward_components_per_step(p)["postural"].tolist()
([10.0, 20.0], [4.0, nan])
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from adherent_lite.envs.push_recovery import AGENT_DT
from adherent_lite.envs.rewards import TABLE_4_2, TERM_NAMES

TERM_PREFIX = "reward_terms/"


def read_progress(source) -> dict[str, np.ndarray]:
    """Columns of a training CSV (a path or a text stream) as float arrays; empty cells become NaN.

    Raises FileNotFoundError for a missing file and ValueError for a CSV without rows or without
    the ``timesteps`` column.
    """
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"progress file {path} does not exist")
        text = path.read_text()
    elif isinstance(source, io.TextIOBase):
        text = source.read()
    else:
        raise TypeError(f"source must be a path or a text stream; got {type(source).__name__}")
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows:
        raise ValueError("progress CSV has no data rows")
    if "timesteps" not in rows[0]:
        raise ValueError(f"progress CSV needs a 'timesteps' column; got {list(rows[0])}")

    def number(x):
        try:
            return float(x)
        except (TypeError, ValueError):
            return np.nan

    return {name: np.array([number(r.get(name)) for r in rows]) for name in rows[0] if name is not None}


def reward_components_per_step(progress: dict) -> dict[str, np.ndarray]:
    """Per-step mean of each weighted reward term: ``reward_terms/<name>`` / ``ep_length_mean``.

    The CSV logs per-episode *sums* averaged over recent episodes; dividing by the mean episode length
    (agent steps) gives the per-step average that Fig. 4.3 plots (a ratio of means, close to the mean
    of the per-episode ratios when episode lengths vary little within the logging window).
    """
    if "ep_length_mean" not in progress:
        raise ValueError("progress needs an 'ep_length_mean' column")
    length = np.asarray(progress["ep_length_mean"], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {name[len(TERM_PREFIX):]: np.asarray(col, dtype=float) / length
                for name, col in progress.items() if name.startswith(TERM_PREFIX)}


def _axes(ax, n: int = 1, ncols: int = 1, size=(4.0, 3.0)):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax
    nrows = -(-n // ncols)
    _, axes = plt.subplots(nrows, ncols, figsize=(size[0] * ncols, size[1] * nrows), squeeze=False)
    return axes.ravel()[0] if n == 1 else axes.ravel()


def plot_learning_curves(progress: dict, axes=None, label: str | None = None):
    """Fig. 4.2 analogue: mean episode return (left) and duration in seconds (right) vs agent steps.

    A ``curriculum_level`` column (runs with a curriculum) is drawn dashed on the duration plot's right axis.
    """
    for name in ("timesteps", "ep_return_mean", "ep_length_mean"):
        if name not in progress:
            raise ValueError(f"progress needs a {name!r} column")
    axes = _axes(axes, 2, 2)
    steps = progress["timesteps"]
    axes[0].plot(steps, progress["ep_return_mean"], label=label)
    axes[0].set(xlabel="agent steps", ylabel="mean episode return")
    axes[0].set_title("episode reward (cf. Fig. 4.2 left)", fontsize=9)
    axes[1].plot(steps, progress["ep_length_mean"] * AGENT_DT, label=label)
    axes[1].set(xlabel="agent steps", ylabel="mean episode duration (s)")
    axes[1].set_title("episode duration (cf. Fig. 4.2 right, limit 150 s)", fontsize=9)
    if "curriculum_level" in progress:  # runs with adherent_lite.envs.curriculum (not in the thesis)
        level = axes[1].twinx()
        level.plot(steps, progress["curriculum_level"], color="0.4", ls="--", lw=1.0)
        level.set_ylim(0.0, 1.05)
        level.set_ylabel("curriculum level (dashed)", fontsize=8)
    return axes


def plot_reward_components(progress: dict, axes=None):
    """Fig. 4.3 analogue: per-step weighted value of the 12 terms vs agent steps, weight dashed."""
    per_step = reward_components_per_step(progress)
    missing = [n for n in TERM_NAMES if n not in per_step]
    if missing:
        raise ValueError(f"progress lacks the reward terms {missing}")
    axes = _axes(axes, len(TABLE_4_2), 4, size=(3.2, 2.3))
    if len(axes) < len(TABLE_4_2):
        raise ValueError(f"need {len(TABLE_4_2)} axes; got {len(axes)}")
    for ax, term in zip(axes, TABLE_4_2):
        ax.plot(progress["timesteps"], per_step[term.name])
        ax.axhline(max(term.weight, 0.0), color="k", ls="--", lw=0.8)
        ax.set_title(f"{term.name} ({term.category}, w={term.weight:g})", fontsize=8)
        ax.tick_params(labelsize=7)
    return axes


def _grid_image(values, rows, cols, col_labels, name: str, ax, fontsize=None, rotation=0, **imshow):
    """A (rows x cols) grid as an image, magnitude rows and labelled columns; returns (ax, image, values)."""
    values = np.asarray(values, dtype=float)
    if values.shape != (len(rows), len(cols)):
        raise ValueError(f"{name} shape {values.shape} does not match magnitudes x {len(cols)} columns")
    ax = _axes(ax)
    image = ax.imshow(values, origin="lower", aspect="auto", vmin=0.0, **imshow)
    ax.set_xticks(range(len(cols)), col_labels, fontsize=fontsize, rotation=rotation)
    ax.set_yticks(range(len(rows)), [f"{m:g}" for m in rows], fontsize=fontsize)
    return ax, image, values


def plot_success_map(result, ax=None, title: str | None = None):
    """Fig. 4.5 analogue: success rate per push magnitude (rows) and direction (columns, 0 = forward)."""
    angles = np.asarray(result.angles)
    ax, image, _ = _grid_image(result.success_rate, np.asarray(result.magnitudes), angles,
                               [f"{a:.2f}" for a in angles], "success_rate", ax, fontsize=7, rotation=45, vmax=1.0,
                               cmap="RdYlGn")
    ax.set(xlabel="push direction (rad, 0 = forward)", ylabel="push magnitude (N)")
    ax.set_title(title or f"success rate, mu = {result.friction:g}", fontsize=9)
    return ax, image


def time_standing(result, magnitude: float) -> np.ndarray:
    """Per direction, the mean time (s) the robot stood after the onset of the ``magnitude`` N push.

    A trial that stood counts ``check_time - push_time`` (the whole window); one that fell, its fall
    time minus ``push_time`` (negative if it fell before the push).
    """
    mags = np.asarray(result.magnitudes, float)
    hits = np.flatnonzero(np.isclose(mags, magnitude))
    if hits.size == 0:
        raise ValueError(f"magnitude {magnitude} N is not in the result; it has {mags.tolist()}")
    i = int(hits[0])
    window = result.check_time - result.push_time
    t = np.where(result.success[i], window, result.fall_times[i] - result.push_time)
    return t.mean(axis=-1)


def plot_time_standing(results: dict, magnitude: float, ax=None, title: str | None = None):
    """Polar plot: time stood after a ``magnitude`` N push per direction (0 = forward), one line per result.

    ``results`` maps labels to :class:`~adherent_lite.envs.PlanarPushResult`; the outer ring is the
    protocol's window (a trial that stood). Returns the axes.
    """
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("results is empty: pass {label: PlanarPushResult}")
    if ax is None:
        _, ax = plt.subplots(subplot_kw={"projection": "polar"}, figsize=(4.5, 4.5))
    window = 0.0
    for label, r in results.items():
        t = time_standing(r, magnitude)
        angles = np.asarray(r.angles, float)
        ax.plot(np.r_[angles, angles[:1]], np.r_[t, t[:1]], marker="o", label=label)
        window = max(window, r.check_time - r.push_time)
    ax.set_ylim(0, window * 1.05)
    ax.set_theta_zero_location("N")  # forward up; positive angles (towards the robot's left) to the left
    ax.set_title(title or f"time standing after a {magnitude:g} N push [s]", fontsize=9)
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.15, -0.2))
    return ax


def plot_consecutive_pushes(result, ax=None, title: str | None = None):
    """Fig. 4.6 analogue: mean consecutive pushes withstood per magnitude (rows) and duration (columns)."""
    durs = np.asarray(result.durations)
    ax, image, mean = _grid_image(result.mean_consecutive, np.asarray(result.magnitudes), durs,
                                  [f"{d:g}" for d in durs], "mean_consecutive", ax, cmap="viridis")
    for i, j in np.ndindex(mean.shape):
        ax.text(j, i, f"{mean[i, j]:.1f}", ha="center", va="center", color="w", fontsize=8)
    ax.set(xlabel="push duration (s)", ylabel="push magnitude (N)")
    ax.set_title(title or f"pushes on {result.link}", fontsize=9)
    return ax, image


def plot_standing_episodes(results: dict, ax=None, title: str | None = None):
    """Time stood (s, log scale) per episode of a standing test, one marker series per controller.

    ``results`` maps labels to :class:`~adherent_lite.envs.evaluation.StandingResult` of the same
    episodes (an episode that stood to the end counts its ``episode_length``; it may have fewer
    episodes than another result: the first ones). Returns the axes.
    """
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("results is empty: pass {label: StandingResult}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 3.2))
    markers = "osD^vx+"
    for k, (label, r) in enumerate(results.items()):
        t = np.where(r.success, r.episode_length, r.fall_times)
        ax.plot(np.arange(len(t)), t, ls="none", marker=markers[k % len(markers)], mfc="none", label=label)
    ax.set_yscale("log")
    ax.set(xlabel="episode", ylabel="time stood (s)")
    ax.set_title(title or "time stood per episode", fontsize=9)
    ax.legend(fontsize=7)
    return ax


def plot_landing_difficulty(table, edges, ax=None, title: str | None = None):
    """Share of episodes stood per bin of the DCM's excursion at the reset, one bar group per bin and a
    bar per controller of ``table`` (a :class:`~adherent_lite.envs.landing.LandingTable`), with each
    bin's episode count on the axis. Returns the axes."""
    import matplotlib.pyplot as plt

    from adherent_lite.envs.landing import success_by_excursion

    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 3.2))
    e = np.asarray(edges, dtype=float)
    width = 0.8 / max(len(table.stood), 1)
    for k, (name, stood) in enumerate(table.stood.items()):
        rates, counts = success_by_excursion(table.dcm_excursion, stood, e)
        ax.bar(np.arange(len(counts)) + (k - 0.5 * (len(table.stood) - 1)) * width, np.nan_to_num(rates), width,
               label=name)

    def edge(x):
        return "−∞" if x == -np.inf else "∞" if x == np.inf else f"{100 * x:g}"

    ax.set_xticks(np.arange(len(counts)), [f"[{edge(a)}, {edge(b)})\n{n} ep." for a, b, n in zip(e, e[1:], counts)],
                  fontsize=7)
    ax.set(xlabel="DCM excursion from the feet at the reset (cm; > 0: outside)", ylabel="share stood", ylim=(0, 1))
    ax.set_title(title or "standing by initial DCM excursion", fontsize=9)
    ax.legend(fontsize=7)
    return ax
