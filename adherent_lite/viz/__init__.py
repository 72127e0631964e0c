"""Pictures: meshcat static-HTML scenes and animations, and matplotlib helpers (all headless)."""

from adherent_lite.viz.meshcat_static import StaticScene, robot_animation, robot_scene
from adherent_lite.viz.plots import plot_robot_skeleton

__all__ = ["StaticScene", "robot_scene", "robot_animation", "plot_robot_skeleton"]
