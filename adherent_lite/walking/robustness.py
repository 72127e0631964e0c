"""Robustness analysis of thesis §6.4.3 (Fig. 6.6, Table 6.2): success over a grid of c_v × c_f.

Taught in ``book/09_adherent_walking.ipynb``.

:func:`robustness_grid` walks each direction for a fixed number of steps at every (c_v, c_f) and
records :attr:`~adherent_lite.walking.simulate.WalkingResult.success` (the one definition of
success) with the scaled step size f̄ and speed v̄ actually planned (:func:`plan_step_and_speed`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_choice, as_count
from adherent_lite.walking.joystick import NOMINAL, JoystickScript
from adherent_lite.walking.simulate import simulate_walking

DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "side": (0.0, 1.0)}
THESIS_SPEED_SCALES = (0.25, 0.33, 0.5, 1.0)
THESIS_STEP_SCALES = (0.2, 0.4, 0.6, 0.8, 1.0)

__all__ = ["DIRECTIONS", "THESIS_SPEED_SCALES", "THESIS_STEP_SCALES", "GridCell", "plan_step_and_speed",
           "robustness_grid", "table_6_2"]


@dataclass(frozen=True)
class GridCell:
    """One walk of the grid: ``direction``, ``speed_scale`` c_v, ``step_scale`` c_f, ``success``,
    planned ``step_size`` f̄ [m] and ``speed`` v̄ [m/s], ``n_steps`` planned, ``failure`` text."""

    direction: str
    speed_scale: float
    step_scale: float
    success: bool
    step_size: float
    speed: float
    n_steps: int
    failure: str


def plan_step_and_speed(steps) -> tuple[float, float]:
    """Average step size f (a swing foot's displacement) and speed v (thesis §6.4.3 footnote 4: step
    length over the swing plus the following double support) of a footstep plan, full steps only."""
    sizes, speeds = [], []
    lifts = sorted(s.t_off for s in steps if np.isfinite(s.t_off))
    for foot in ("left", "right"):
        mine = sorted((s for s in steps if s.foot == foot), key=lambda s: s.t_on)
        for a, b in zip(mine, mine[1:]):
            f = float(np.linalg.norm(b.xy - a.xy))
            next_lift = [t for t in lifts if t > b.t_on]
            if not next_lift or f < 1e-3:
                continue
            sizes.append(f)
            speeds.append(f / (next_lift[0] - a.t_off))
    if not sizes:
        return 0.0, 0.0
    keep = np.asarray(sizes) > 0.75 * np.median(sizes)  # drop the half first and closing steps
    return float(np.mean(np.asarray(sizes)[keep])), float(np.mean(np.asarray(speeds)[keep]))


def robustness_grid(directions=tuple(DIRECTIONS), speed_scales=THESIS_SPEED_SCALES, step_scales=THESIS_STEP_SCALES,
                    n_steps: int = 6, progress=None) -> list[GridCell]:
    """Walk ``n_steps`` steps in each direction at each (c_v, c_f) with the nominal joystick source."""
    from tqdm import tqdm

    n_steps = as_count(n_steps, "n_steps")
    directions = [as_choice(d, "directions", tuple(DIRECTIONS)) for d in directions]
    cells = [(d, c_v, c_f) for d in directions for c_v in speed_scales for c_f in step_scales]
    out = []
    for d, c_v, c_f in tqdm(cells, desc="grid", disable=None if progress is None else not progress):
        f, v = NOMINAL["side" if d == "side" else d]
        T = f / v / c_v  # scaled step duration
        walk = (n_steps + 0.5) * T
        script = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, DIRECTIONS[d], (1, 0)), (1.0 + walk, (0, 0), (1, 0))])
        res = simulate_walking(script, duration=2.0 + walk + 2 * T, speed_scale=c_v, step_scale=c_f, postural="fixed",
                               footsteps="nominal")
        f_bar, v_bar = plan_step_and_speed(res.footsteps)
        out.append(GridCell(d, c_v, c_f, res.success, f_bar, v_bar, res.n_steps, res.failure))
    return out


def table_6_2(cells: list[GridCell]) -> dict[str, dict]:
    """Per direction: nominal (f, v) and (f̄, v̄, c_v, c_f) of the most demanding success (largest v̄)."""
    table = {}
    for d in dict.fromkeys(c.direction for c in cells):
        wins = [c for c in cells if c.direction == d and c.success]
        best = max(wins, key=lambda c: c.speed, default=None)
        f, v = NOMINAL["side" if d == "side" else d]
        table[d] = {"nominal_f": f, "nominal_v": v,
                    **({"f_bar": best.step_size, "v_bar": best.speed, "c_v": best.speed_scale, "c_f": best.step_scale}
                       if best else {"f_bar": None, "v_bar": None, "c_v": None, "c_f": None})}
    return table
