"""The gridworld of chapter 5 (thesis §2.2.2): a finite MDP (:class:`~adherent_lite.rl.mdp.FiniteMDP`)
on a grid with walls, slippery moves, a goal and traps, plus its layout for plotting values on the grid.

Taught in ``book/05_policy_gradients_ppo.ipynb``.

>>> from adherent_lite.rl.mdp import value_iteration
>>> g = gridworld(slip=0.0, traps=())
>>> float(value_iteration(g.mdp).V[g.state((0, 3))]) > 0.9   # next to the goal
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_count, as_real
from adherent_lite.rl.mdp import FiniteMDP

ACTION_NAMES = ("up", "right", "down", "left")
"""Actions of :func:`gridworld`, in order."""
_MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))


@dataclass
class GridWorld:
    """A gridworld MDP plus its layout: ``cells[s]`` is the (row, col) of state s."""

    mdp: FiniteMDP
    shape: tuple[int, int]
    cells: tuple[tuple[int, int], ...]
    walls: frozenset

    def as_grid(self, x) -> np.ndarray:
        """Per-state values on the grid, shape ``shape``, NaN on walls (NaN entries of ``x`` are kept)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.mdp.n_states,):
            raise ValueError(f"x must have one entry per state ({self.mdp.n_states}); got {x.shape}")
        out = np.full(self.shape, np.nan)
        for s, (i, j) in enumerate(self.cells):
            out[i, j] = x[s]
        return out

    def state(self, cell) -> int:
        """The state index of a (row, col) cell."""
        try:
            return self.cells.index(tuple(cell))
        except ValueError:
            raise ValueError(f"cell {tuple(cell)} is not a free cell of the grid") from None


def gridworld(shape=(4, 5), goal=(0, 4), goal_reward: float = 1.0, traps=((1, 4),), trap_reward: float = -1.0,
              walls=((1, 1), (2, 1)), step_reward: float = -0.04, slip: float = 0.2, gamma: float = 0.95,
              start=None) -> GridWorld:
    """A slippery gridworld: move up/right/down/left (``ACTION_NAMES``) on a grid with walls.

    The intended move happens with probability ``1 - slip``; otherwise the agent slides to one of
    the two perpendicular directions (``slip / 2`` each). Moving into a wall or off the grid leaves
    the agent in place. Every move costs ``step_reward``; entering the goal adds ``goal_reward`` and
    entering a trap ``trap_reward``; both are terminal (absorbing, zero reward after). Episodes start
    in ``start`` (a cell) or uniformly over the free non-terminal cells.

    >>> g = gridworld()
    >>> g.mdp.n_states, g.mdp.n_actions
    (18, 4)
    """
    rows, cols = (as_count(n, "shape") for n in shape)
    walls = frozenset(tuple(w) for w in walls)
    slip = as_real(slip, "slip", 0.0, 1.0)
    cells = tuple((i, j) for i in range(rows) for j in range(cols) if (i, j) not in walls)
    index = {c: s for s, c in enumerate(cells)}
    for name, c in [("goal", goal)] + [("traps", t) for t in traps] + ([("start", start)] if start is not None else []):
        if tuple(c) not in index:
            raise ValueError(f"{name} cell {tuple(c)} must be a free cell inside the {rows}x{cols} grid")
    ends = {tuple(goal): float(goal_reward), **{tuple(t): float(trap_reward) for t in traps}}
    S, A = len(cells), len(_MOVES)
    P = np.zeros((S, A, S))
    R = np.zeros((S, A, S))
    terminal = np.array([c in ends for c in cells])
    for s, (i, j) in enumerate(cells):
        if terminal[s]:
            P[s, :, s] = 1.0
            continue
        for a in range(A):
            for d, p in ((a, 1.0 - slip), ((a + 1) % 4, slip / 2), ((a + 3) % 4, slip / 2)):
                ni, nj = i + _MOVES[d][0], j + _MOVES[d][1]
                target = index.get((ni, nj), s)
                P[s, a, target] += p
        R[s] = step_reward + np.array([ends.get(c, 0.0) for c in cells])[None, :]
    rho0 = None
    if start is not None:
        rho0 = np.zeros(S)
        rho0[index[tuple(start)]] = 1.0
    mdp = FiniteMDP(P=P, R=R, gamma=gamma, rho0=rho0, terminal=terminal)
    return GridWorld(mdp=mdp, shape=(rows, cols), cells=cells, walls=walls)
