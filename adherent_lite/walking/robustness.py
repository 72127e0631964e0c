"""Robustness analysis of thesis §6.4.3 (Fig. 6.6, Table 6.2): success over a grid of c_v × c_f.

Taught in ``book/09_adherent_walking.ipynb``.

:func:`robustness_grid` walks each direction for a fixed number of steps at every (c_v, c_f) and
records :attr:`~adherent_lite.walking.simulate.WalkingResult.success` (the one definition of
success) with the scaled step size f̄ and speed v̄ actually planned (:func:`plan_step_and_speed`).

The source is ADHERENT's (``footsteps="mann"``, the default): the shipped MANN's footsteps and its
postural. The nominal f and v of §6.4.3 are then **our generator's**, measured on its unscaled
plan (c_v = c_f = 1, :func:`generator_nominal`), and they size each cell's walk (a step lasts
f / v / c_v). With ``footsteps="nominal"`` the plain plan of
:func:`~adherent_lite.walking.joystick.nominal_footsteps` walks at the thesis' nominal f and v
(:data:`~adherent_lite.walking.joystick.NOMINAL`) with the fixed postural.

f is a swing foot's displacement, as everywhere in this package
(:data:`~adherent_lite.walking.joystick.NOMINAL`); in straight walking it is twice the foot-to-foot
step. Measured on 8 s plans: the shipped MANN's unscaled forward plan has f = 56 cm (foot-to-foot
28 cm, the thesis' nominal f of Table 6.2) at v = 0.80 m/s, a step every 0.70 s; backward 42 cm at
0.53 m/s, side 29 cm at 0.33 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_choice, as_count, as_positive
from adherent_lite.walking.joystick import NOMINAL, JoystickScript
from adherent_lite.walking.extract import scale_factor
from adherent_lite.walking.simulate import simulate_walking, walking_source

DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "side": (0.0, 1.0)}
THESIS_SPEED_SCALES = (0.25, 0.33, 0.5, 1.0)
THESIS_STEP_SCALES = (0.2, 0.4, 0.6, 0.8, 1.0)
THESIS_TABLE_6_2 = {
    "forward": {"nominal_v": 0.525, "nominal_f": 0.280, "v_bar": 0.158, "f_bar": 0.168, "c_v": 0.5, "c_f": 0.6},
    "backward": {"nominal_v": 0.175, "nominal_f": 0.195, "v_bar": 0.07, "f_bar": 0.079, "c_v": 1.0, "c_f": 0.4},
    "side": {"nominal_v": 0.24, "nominal_f": 0.175, "v_bar": 0.072, "f_bar": 0.105, "c_v": 0.5, "c_f": 0.6},
}
"""Thesis Table 6.2 (iCub v2.7): nominal v [m/s], f [m] of its MANN and, on the real robot, v̄, f̄ of the
most demanding success at (c_v, c_f); the keys of :func:`table_6_2`."""

__all__ = ["DIRECTIONS", "THESIS_SPEED_SCALES", "THESIS_STEP_SCALES", "THESIS_TABLE_6_2", "GridCell",
           "plan_step_and_speed", "generator_nominal", "robustness_grid", "table_6_2", "table_6_2_markdown"]


@dataclass(frozen=True)
class GridCell:
    """One walk of the grid: ``direction``, ``speed_scale`` c_v, ``step_scale`` c_f, ``success``,
    planned ``step_size`` f̄ [m] and ``speed`` v̄ [m/s], ``n_steps`` taken, ``failure`` text, and the
    source's unscaled ``nominal_step_size`` f [m] and ``nominal_speed`` v [m/s] (``footsteps`` the source)."""

    direction: str
    speed_scale: float
    step_scale: float
    success: bool
    step_size: float
    speed: float
    n_steps: int
    failure: str
    nominal_step_size: float
    nominal_speed: float
    footsteps: str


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


def _walk_script(direction: str, stop: float | None = None) -> JoystickScript:
    """Stand for 1 s, then walk along ``direction`` (until ``stop`` [s], then stand)."""
    entries = [(0.0, (0, 0), (1, 0)), (1.0, DIRECTIONS[direction], (1, 0))]
    return JoystickScript(entries + ([(stop, (0, 0), (1, 0))] if stop is not None else []))


def generator_nominal(direction: str, robot=None, duration: float = 8.0) -> tuple[float, float, float]:
    """Nominal (f [m], v [m/s]) of the shipped MANN walking along ``direction`` (a key of
    :data:`DIRECTIONS`) and the time [s] of its first touchdown: :func:`plan_step_and_speed` on the
    footsteps of its unscaled plan (c_v = c_f = 1) over ``duration`` seconds."""
    from adherent_lite.robots import icub

    direction = as_choice(direction, "direction", tuple(DIRECTIONS))
    steps = walking_source(_walk_script(direction), as_positive(duration, "duration"), robot or icub(),
                           footsteps="mann").steps
    f, v = plan_step_and_speed(steps)
    if f == 0.0:
        raise RuntimeError(f"the MANN took no full step walking {direction} in {duration} s")
    return f, v, min(s.t_on for s in steps if s.t_on > 0)


def robustness_grid(directions=tuple(DIRECTIONS), speed_scales=THESIS_SPEED_SCALES, step_scales=THESIS_STEP_SCALES,
                    n_steps: int = 6, progress=None, footsteps: str = "mann") -> list[GridCell]:
    """Walk at least ``n_steps`` steps in each direction at each (c_v, c_f) (module docstring).

    ``footsteps`` "mann" (MANN footsteps and postural; the script walks to the end, which comes
    (first touchdown + (n_steps + 1) f / v) / c_v seconds in, with our generator's f, v) or
    "nominal" (the nominal plan and the fixed postural; the script stops after n_steps + 1/2 steps
    at the thesis' f, v). ``progress`` None: a tqdm bar when attached to a terminal or notebook.
    """
    from tqdm import tqdm

    from adherent_lite.robots import icub
    from adherent_lite.walking.joystick import mann_trajectory

    n_steps = as_count(n_steps, "n_steps")
    footsteps = as_choice(footsteps, "footsteps", ("mann", "nominal"))
    directions = [as_choice(d, "directions", tuple(DIRECTIONS)) for d in directions]
    speed_scales = [scale_factor(c, "speed_scales") for c in speed_scales]
    step_scales = [scale_factor(c, "step_scales") for c in step_scales]
    robot = icub()
    nominal, trajectories, out = {}, {}, []
    cells = [(d, c_v, c_f) for d in directions for c_v in speed_scales for c_f in step_scales]
    for d, c_v, c_f in tqdm(cells, desc="grid", disable=None if progress is None else not progress):
        if footsteps == "nominal":
            f, v = NOMINAL[d]
            T = f / v / c_v  # scaled step duration
            walk = (n_steps + 0.5) * T
            res = simulate_walking(_walk_script(d, stop=1.0 + walk), duration=2.0 + walk + 2 * T, speed_scale=c_v,
                                   step_scale=c_f, postural="fixed", footsteps="nominal")
        else:
            if d not in nominal:
                nominal[d] = generator_nominal(d, robot=robot)
            f, v, first = nominal[d]
            duration = (first + (n_steps + 1) * f / v) / c_v
            if (d, c_v) not in trajectories:  # the same MANN trajectory for every c_f
                trajectories[d, c_v] = mann_trajectory(_walk_script(d), duration * c_v, robot=robot, time_scale=c_v)
            res = simulate_walking(trajectories[d, c_v], duration=duration, speed_scale=c_v, step_scale=c_f,
                                   postural="mann")
        f_bar, v_bar = plan_step_and_speed(res.footsteps)
        out.append(GridCell(d, c_v, c_f, res.success, f_bar, v_bar, res.n_steps, res.failure, f, v, footsteps))
    return out


def table_6_2(cells: list[GridCell]) -> dict[str, dict]:
    """Per direction: the source's nominal (f, v) (our generator's for a MANN grid, the thesis' for a
    nominal one) and (f̄, v̄, c_v, c_f) of the most demanding success (largest v̄)."""
    table = {}
    for d in dict.fromkeys(c.direction for c in cells):
        mine = [c for c in cells if c.direction == d]
        best = max((c for c in mine if c.success), key=lambda c: c.speed, default=None)
        table[d] = {"nominal_f": mine[0].nominal_step_size, "nominal_v": mine[0].nominal_speed,
                    **({"f_bar": best.step_size, "v_bar": best.speed, "c_v": best.speed_scale, "c_f": best.step_scale}
                       if best else {"f_bar": None, "v_bar": None, "c_v": None, "c_f": None})}
    return table


def table_6_2_markdown(table: dict[str, dict]) -> str:
    """A :func:`table_6_2` result as a Markdown table next to :data:`THESIS_TABLE_6_2`: v [m/s] and f [cm],
    nominal and of the most demanding success, ours and the thesis', and our nominal v / 2, f / 2 (the
    foot-to-foot reading of f, module docstring); "—" where a direction was not walked or never succeeded."""
    def ours(d, key, scale, digits):
        value = table.get(d, {}).get(key)
        return "—" if value is None else f"{value * scale:.{digits}f}"

    rows = ["| | " + " | ".join(THESIS_TABLE_6_2) + " |", "|---|" + "---|" * len(THESIS_TABLE_6_2)]
    for label, key, scale, digits in (("nominal v [m/s]", "nominal_v", 1, 3), ("nominal f [cm]", "nominal_f", 100, 1),
                                      ("v̄ [m/s]", "v_bar", 1, 3), ("f̄ [cm]", "f_bar", 100, 1)):
        rows.append(f"| {label}, ours | " + " | ".join(ours(d, key, scale, digits) for d in THESIS_TABLE_6_2) + " |")
        rows.append(f"| {label}, thesis | " + " | ".join(f"{THESIS_TABLE_6_2[d][key] * scale:.{digits}f}"
                                                          for d in THESIS_TABLE_6_2) + " |")
    rows.append("| nominal v / 2 [m/s], ours | " + " | ".join(ours(d, "nominal_v", 0.5, 3) for d in THESIS_TABLE_6_2) + " |")
    rows.append("| nominal f / 2 [cm], ours | " + " | ".join(ours(d, "nominal_f", 50, 1) for d in THESIS_TABLE_6_2) + " |")
    for who, source in (("ours", table), ("thesis (real robot)", THESIS_TABLE_6_2)):
        rows.append(f"| (c_v, c_f) of v̄, {who} | " + " | ".join(
            "—" if source.get(d, {}).get("c_v") is None else f"({source[d]['c_v']}, {source[d]['c_f']})"
            for d in THESIS_TABLE_6_2) + " |")
    return "\n".join(rows)
