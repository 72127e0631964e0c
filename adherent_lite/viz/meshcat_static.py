"""Meshcat scenes as self-contained static HTML, with no server (``docs/architecture.md`` §5).

Taught in ``book/00_preface.ipynb`` (and used by 02, 06 and 07).

meshcat's own ``Visualizer.static_html`` asks a running ZMQ server for the scene. Notebooks run
headless in CI, so :class:`StaticScene` records the same drawing commands meshcat would send
(``SetObject``, ``SetTransform``, ``SetAnimation``), packs them with msgpack exactly as the server
does, and inlines them with the viewer's JavaScript into one HTML page that any browser opens
offline. ``robot_scene`` and ``robot_animation`` draw iCub v2.7 from its visual meshes.
"""

from __future__ import annotations

import base64
import html as html_lib
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_array, as_positive, as_times

DEFAULT_MESH_CELL = 0.006  # metres: vertex-clustering cell for the iCub meshes (273 k -> 81 k faces, ~2.5 MB of HTML)


def _meshcat():
    import meshcat.animation
    import meshcat.commands
    import meshcat.geometry
    import meshcat.path
    import umsgpack

    return meshcat, umsgpack


class StaticScene:
    """Collects meshcat drawing commands and renders them as a standalone HTML page.

    >>> import meshcat.geometry as g
    >>> scene = StaticScene()
    >>> scene.set_object("box", g.Box([0.1, 0.2, 0.3]))
    >>> scene.set_transform("box", np.eye(4))
    >>> "MeshCat.Viewer" in scene.to_html()
    True
    """

    def __init__(self):
        self._commands: list[bytes] = []

    def _path(self, path: str):
        meshcat, _ = _meshcat()
        parts = tuple(p for p in path.split("/") if p)
        if not parts:
            raise ValueError("scene path must name an object, e.g. 'robot/l_foot'")
        return meshcat.path.Path(("meshcat",) + parts)

    def _record(self, command) -> None:
        _, umsgpack = _meshcat()
        self._commands.append(umsgpack.packb(command.lower()))

    def set_object(self, path: str, geometry, material=None) -> None:
        """Add a geometry (meshcat.geometry.*) at ``path``."""
        meshcat, _ = _meshcat()
        self._record(meshcat.commands.SetObject(geometry, material, self._path(path)))

    def set_transform(self, path: str, H) -> None:
        """Place the object at ``path`` with the 4×4 homogeneous transform ``H``."""
        from adherent_lite.rigid import as_transform

        meshcat, _ = _meshcat()
        self._record(meshcat.commands.SetTransform(as_transform(H, "H"), self._path(path)))

    def set_animation(self, transforms: dict[str, list[np.ndarray]], fps: float, repetitions: int = 1,
                      play: bool = True) -> None:
        """Keyframe animation: ``transforms[path][k]`` is the pose of ``path`` at frame ``k``."""
        from adherent_lite.rigid import as_transform

        meshcat, _ = _meshcat()
        fps = as_positive(fps, "fps")
        animation = meshcat.animation.Animation(default_framerate=fps)
        for path, poses in transforms.items():
            node = _PathHolder(self._path(path))
            for k, H in enumerate(poses):
                with animation.at_frame(node, k) as frame:
                    frame.set_transform(as_transform(H, f"transforms[{path!r}][{k}]"))
        self._record(meshcat.commands.SetAnimation(animation, play=play, repetitions=repetitions))

    def to_html(self) -> str:
        """The whole scene as one HTML document (viewer JavaScript inlined)."""
        meshcat, _ = _meshcat()
        js_path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        commands = "".join(
            'fetch("data:application/octet-binary;base64,{}").then(r => r.arrayBuffer())'
            ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));\n".format(
                base64.b64encode(c).decode("ascii"))
            for c in self._commands
        )
        return (
            "<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>adherent_lite scene</title>"
            "<style>body{margin:0}#meshcat-pane{width:100vw;height:100vh;overflow:hidden}</style>"
            "</head><body><div id=\"meshcat-pane\"></div>\n<script>" + js_path.read_text() + "</script>\n"
            "<script>var viewer = new MeshCat.Viewer(document.getElementById('meshcat-pane'));\n"
            + commands + "</script></body></html>"
        )

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_html` to ``path`` and return it."""
        path = Path(path)
        path.write_text(self.to_html())
        return path

    def display(self, height: int = 400):
        """An ``IPython.display.HTML`` iframe that shows the scene inside a notebook."""
        from IPython.display import HTML

        srcdoc = html_lib.escape(self.to_html(), quote=True)
        # Wrapped in a <div>: IPython warns about bare iframes, which it would rather see as IFrame(url).
        return HTML(f'<div><iframe srcdoc="{srcdoc}" style="width:100%;height:{int(height)}px;border:none"></iframe></div>')

    @property
    def n_commands(self) -> int:
        return len(self._commands)


class _PathHolder:
    """The minimal object meshcat.animation.Animation.at_frame expects (it only reads ``.path``)."""

    def __init__(self, path):
        self.path = path


class _RobotGeometry:
    """The robot's visual meshes (pinocchio GeometryModel) and their world poses at a configuration."""

    def __init__(self, robot):
        import pinocchio as pin

        from adherent_lite.kinematics import Kinematics

        self.robot = robot
        self.model = pin.buildGeomFromUrdf(robot.model, robot.urdf_path, pin.GeometryType.VISUAL,
                                           package_dirs=[robot.package_dir])
        self._geom_data = self.model.createData()
        self._kinematics = Kinematics.from_robot(robot)

    def names(self, prefix: str) -> list[str]:
        return [f"{prefix}/{obj.name}" for obj in self.model.geometryObjects]

    def add_to(self, scene: StaticScene, prefix: str, mesh_cell: float, color) -> None:
        import meshcat.geometry as g

        from adherent_lite.viz.meshes import load_mesh

        for obj, path in zip(self.model.geometryObjects, self.names(prefix)):
            vertices, faces = load_mesh(obj.meshPath, tuple(float(x) for x in obj.meshScale), mesh_cell)
            rgb = color if color is not None else obj.meshColor[:3]
            hexcolor = int(255 * rgb[0]) << 16 | int(255 * rgb[1]) << 8 | int(255 * rgb[2])
            scene.set_object(path, g.TriangularMeshGeometry(vertices, faces), g.MeshLambertMaterial(color=hexcolor))

    def poses(self, H_base, s) -> list[np.ndarray]:
        import pinocchio as pin

        kin = self._kinematics.update(H_base, s)  # joint placements; the meshes follow their joints
        pin.updateGeometryPlacements(self.robot.model, kin.data, self.model, self._geom_data)
        return [self._geom_data.oMg[i].homogeneous for i in range(self.model.ngeoms)]


def _add_ground(scene: StaticScene) -> None:
    import meshcat.geometry as g

    scene.set_object("ground", g.Box([2.0, 2.0, 0.002]), g.MeshLambertMaterial(color=0xDDDDDD))
    ground_pose = np.eye(4)
    ground_pose[2, 3] = -0.001
    scene.set_transform("ground", ground_pose)


def robot_scene(robot, H_base=None, s=None, scene: StaticScene | None = None, prefix: str = "robot",
                mesh_cell: float = DEFAULT_MESH_CELL, color=None, ground: bool = True) -> StaticScene:
    """A static scene of ``robot`` (e.g. :func:`adherent_lite.robots.icub`) at one configuration.

    ``H_base`` defaults to the base 0.6 m above the ground (iCub standing straight), ``s`` to zeros.
    ``color`` (RGB in [0, 1]) overrides the model's mesh colours, e.g. to tell two robots apart.
    """
    scene = scene or StaticScene()
    H_base = _default_base(H_base)
    s = robot.neutral_joints() if s is None else robot.check_joints(s)
    geometry = _RobotGeometry(robot)
    geometry.add_to(scene, prefix, mesh_cell, color)
    for path, H in zip(geometry.names(prefix), geometry.poses(H_base, s)):
        scene.set_transform(path, H)
    if ground:
        _add_ground(scene)
    return scene


def robot_animation(robot, times, H_base_traj, s_traj, scene: StaticScene | None = None,
                    prefix: str = "robot", mesh_cell: float = DEFAULT_MESH_CELL, color=None,
                    repetitions: int = 1, ground: bool = True) -> StaticScene:
    """Keyframe animation of a trajectory: ``H_base_traj`` (T, 4, 4), ``s_traj`` (T, 32).

    ``times`` (T,) must be uniformly spaced; it sets the playback rate.
    """
    times = as_times(times, "times", increasing=True)
    H_base_traj = as_array(H_base_traj, (...,), "H_base_traj")
    s_traj = as_array(s_traj, (...,), "s_traj")
    T = times.size
    if T < 2 or H_base_traj.shape != (T, 4, 4) or s_traj.shape != (T, robot.n_joints):
        raise ValueError(f"expected times (T,), H_base_traj (T, 4, 4), s_traj (T, {robot.n_joints}) with T >= 2; "
                         f"got {times.shape}, {H_base_traj.shape}, {s_traj.shape}")
    dt = np.diff(times)
    if np.ptp(dt) > 1e-6 * max(1.0, dt.mean()):
        raise ValueError("times must be uniformly spaced (one keyframe per period)")
    scene = robot_scene(robot, H_base_traj[0], s_traj[0], scene, prefix, mesh_cell, color, ground)
    geometry = _RobotGeometry(robot)
    paths = geometry.names(prefix)
    tracks: dict[str, list[np.ndarray]] = {path: [] for path in paths}
    for H, s in zip(H_base_traj, s_traj):
        for path, pose in zip(paths, geometry.poses(H, s)):
            tracks[path].append(pose)
    scene.set_animation(tracks, fps=1.0 / dt.mean(), repetitions=repetitions)
    return scene


def _default_base(H_base):
    from adherent_lite.rigid import as_transform

    if H_base is None:
        H_base = np.eye(4)
        H_base[2, 3] = 0.6
    return as_transform(H_base, "H_base")
