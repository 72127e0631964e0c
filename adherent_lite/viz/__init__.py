"""Pictures: meshcat static-HTML scenes and animations, and matplotlib helpers (all headless).

Taught in ``book/00_preface.ipynb`` (and used by 02, 06 and 07).
"""

from adherent_lite.viz.meshcat_static import StaticScene, robot_animation, robot_scene
from adherent_lite.viz.plots import plot_robot_skeleton

__all__ = ["StaticScene", "robot_scene", "robot_animation", "plot_robot_skeleton"]
