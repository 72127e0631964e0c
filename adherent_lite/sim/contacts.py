"""Contact measurements of the simulated iCub: feet wrenches, centres of pressure, ZMP, fallen links.

Taught in book/06_push_recovery.ipynb (and used by the walking chapter). Thesis §1.3: on flat ground
the ZMP is the point of the ground where the horizontal moments of the contact wrenches vanish; with
two feet it is each foot's centre of pressure (CoP) averaged with the feet's vertical forces as
weights (Eq. 1.3.12 applied to the sum of the two wrenches).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FEET = ("left", "right")

MIN_VERTICAL_FORCE = 1.0
"""Vertical force (N) under which a foot (or the pair, for the ZMP) is treated as not loaded."""


@dataclass(frozen=True)
class FootContact:
    """The contact points of one foot with the ground at one instant (inertial frame).

    ``points`` (k, 3) on the ground, ``forces`` (k, 3) the forces the ground exerts on the foot
    (normal plus both friction directions), ``normal_forces`` (k,) their normal magnitudes.
    """

    points: np.ndarray
    forces: np.ndarray
    normal_forces: np.ndarray

    @property
    def touching(self) -> bool:
        return len(self.normal_forces) > 0

    @property
    def vertical_force(self) -> float:
        return float(self.forces[:, 2].sum()) if self.touching else 0.0

    def wrench(self, point) -> np.ndarray:
        """The resultant wrench [force; torque] (6,) about ``point`` (3,), inertial frame."""
        f = self.forces.sum(axis=0) if self.touching else np.zeros(3)
        tau = np.cross(self.points - np.asarray(point, float), self.forces).sum(axis=0) if self.touching else np.zeros(3)
        return np.concatenate([f, tau])

    def cop(self) -> np.ndarray | None:
        """Centre of pressure (3,) on the ground (normal-force weighted contact point), or None if unloaded."""
        if not self.touching or self.normal_forces.sum() < MIN_VERTICAL_FORCE:
            return None
        return self.normal_forces @ self.points / self.normal_forces.sum()


@dataclass(frozen=True)
class ContactState:
    """Contacts of the robot with the ground: one :class:`FootContact` per foot, and the other links touching."""

    left: FootContact
    right: FootContact
    other_links: frozenset

    def foot(self, name: str) -> FootContact:
        if name not in FEET:
            raise ValueError(f"foot must be 'left' or 'right'; got {name!r}")
        return self.left if name == "left" else self.right

    def zmp(self) -> np.ndarray | None:
        """Global ZMP (3,) on the ground (z = 0): the feet's CoPs weighted by their vertical forces, or None."""
        weights, cops = [], []
        for foot in (self.left, self.right):
            c = foot.cop()
            if c is not None:
                weights.append(foot.vertical_force)
                cops.append(c)
        if not weights or sum(weights) < MIN_VERTICAL_FORCE:
            return None
        return np.asarray(weights) @ np.asarray(cops) / sum(weights)


def read_contacts(p, cid: int, body: int, ground: int, feet: tuple[int, int], link_names: dict) -> ContactState:
    """Parse ``getContactPoints(body, ground)`` into a :class:`ContactState`.

    A foot contact counts when its normal force is positive; any other link counts as touching when it
    has a positive normal force or penetrates (distance < 0), which is how falls are detected.
    """
    per_foot = ([], [])
    others = set()
    for c in p.getContactPoints(body, ground, physicsClientId=cid):
        link, fn = c[3], c[9]
        if link in feet:
            if fn > 0.0:
                force = fn * np.asarray(c[7]) + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13])
                per_foot[feet.index(link)].append((c[6], force, fn))
        elif fn > 0.0 or c[8] < 0.0:
            others.add(link_names[link])

    def pack(rows):
        if not rows:
            return FootContact(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        pts, forces, fn = zip(*rows)
        return FootContact(np.asarray(pts, float), np.asarray(forces, float), np.asarray(fn, float))

    return ContactState(pack(per_foot[0]), pack(per_foot[1]), frozenset(others))
