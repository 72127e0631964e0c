"""A simulated walk replayed in meshcat with its footsteps (thesis Fig. 6.4: the robot and the footstep sequence).

Taught in ``book/09_adherent_walking.ipynb``.

:func:`walking_animation` turns a :class:`~adherent_lite.walking.simulate.WalkingResult` into a
static-HTML :class:`~adherent_lite.viz.StaticScene`: the robot at its measured base poses ᴵH_B and
joint positions (:func:`adherent_lite.viz.robot_animation`), and each planned footstep of the walk
as a flat box the size of the sole's contact rectangle (read from the model,
:meth:`adherent_lite.robots.ICub.sole_rectangle`), blue for the left foot and red for the right, as
in the notebook's top view.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_count

FOOT_COLORS = {"left": 0x1F77B4, "right": 0xD62728}
FOOTPRINT_THICKNESS = 0.002  # m: a flat box lying on the ground

__all__ = ["walking_animation", "footprint_pose"]


def footprint_pose(step, rectangle) -> np.ndarray:
    """World pose (4, 4) of the centre of a footstep's sole rectangle, the box lying on the ground (z = 0)."""
    c, s = np.cos(step.yaw), np.sin(step.yaw)
    H = np.eye(4)
    H[:2, :2] = [[c, -s], [s, c]]
    centre = np.array([0.5 * (rectangle.x_min + rectangle.x_max), 0.5 * (rectangle.y_min + rectangle.y_max)])
    H[:2, 3] = step.xy + H[:2, :2] @ centre
    H[2, 3] = 0.5 * FOOTPRINT_THICKNESS
    return H


def walking_animation(result, robot=None, stride: int = 5, **kwargs):
    """A meshcat :class:`~adherent_lite.viz.StaticScene` replaying ``result`` every ``stride``-th control
    step (5: 20 frames per second) with the footsteps planned up to its last instant.

    ``robot`` default :func:`adherent_lite.robots.icub`; ``kwargs`` go to
    :func:`adherent_lite.viz.robot_animation` (e.g. ``mesh_cell``). ``.display()`` embeds the scene in a
    notebook, ``.save(path)`` writes a standalone HTML file.
    """
    import meshcat.geometry as g

    from adherent_lite.robots import icub
    from adherent_lite.viz import robot_animation
    from adherent_lite.walking.simulate import WalkingResult

    if not isinstance(result, WalkingResult):
        raise TypeError(f"result must be a WalkingResult (from simulate_walking); got {type(result).__name__}")
    stride = as_count(stride, "stride")
    robot = robot or icub()
    idx = np.arange(0, len(result.t), stride)
    if len(idx) < 2:
        raise ValueError(f"result needs at least 2 samples at stride {stride} to animate; it has {len(result.t)}")
    scene = robot_animation(robot, result.t[idx], result.base_poses[idx], result.joint_positions[idx], **kwargs)
    shown = [s for s in result.footsteps if s.t_on <= result.t[-1]]
    for i, step in enumerate(sorted(shown, key=lambda s: s.t_on)):
        rect = robot.sole_rectangle(step.foot)
        path = f"footsteps/{i:02d}_{step.foot}"
        scene.set_object(path, g.Box([rect.length, rect.width, FOOTPRINT_THICKNESS]),
                         g.MeshLambertMaterial(color=FOOT_COLORS[step.foot], opacity=0.6, transparent=True))
        scene.set_transform(path, footprint_pose(step, rect))
    return scene
