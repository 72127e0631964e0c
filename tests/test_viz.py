"""Static meshcat scenes, mesh decimation and the CLI."""

import base64
import re
import struct

import numpy as np
import pytest
import umsgpack

from adherent_lite import cli
from adherent_lite.robots import icub
from adherent_lite.viz import StaticScene, robot_animation, robot_scene
from adherent_lite.viz.meshes import decimate, read_stl


def _decoded_commands(html):
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", html)]


def _write_binary_stl(path, triangles):
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(triangles)))
        for tri in triangles:
            fh.write(struct.pack("<12fH", 0, 0, 0, *np.ravel(tri), 0))


def test_read_stl_binary_and_ascii(tmp_path):
    tris = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0], [0, 1, 0]]], float)
    _write_binary_stl(tmp_path / "a.stl", tris)
    v, f = read_stl(tmp_path / "a.stl")
    assert v.shape == (4, 3) and f.shape == (2, 3)
    np.testing.assert_allclose(np.sort(v[f].reshape(-1, 3), axis=0), np.sort(tris.reshape(-1, 3), axis=0))
    ascii_text = "solid t\n" + "".join(
        "facet normal 0 0 1\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri) + "endloop\nendfacet\n"
        for tri in tris) + "endsolid t\n"
    (tmp_path / "b.stl").write_text(ascii_text)
    v2, f2 = read_stl(tmp_path / "b.stl")
    np.testing.assert_allclose(v2, v)
    (tmp_path / "c.stl").write_text("not a mesh")
    with pytest.raises(ValueError, match="not an STL file"):
        read_stl(tmp_path / "c.stl")


def test_decimate_preserves_shape_bounds():
    robot = icub()
    import pinocchio as pin

    geom = pin.buildGeomFromUrdf(robot.model, robot.urdf_path, pin.GeometryType.VISUAL, package_dirs=[robot.package_dir])
    obj = geom.geometryObjects[0]
    v, f = read_stl(obj.meshPath)
    v = v * obj.meshScale
    v2, f2 = decimate(v, f, cell=0.006)
    assert f2.shape[0] < f.shape[0]
    assert f2.max() < v2.shape[0]
    # Clustering moves vertices by less than one cell diagonal.
    np.testing.assert_allclose(v2.min(axis=0), v.min(axis=0), atol=0.006 * np.sqrt(3))
    np.testing.assert_allclose(v2.max(axis=0), v.max(axis=0), atol=0.006 * np.sqrt(3))
    with pytest.raises(ValueError, match="cell must be positive"):
        decimate(v, f, 0.0)
    with pytest.raises(ValueError, match="faces must have shape"):
        decimate(v, f[:, :2], 0.01)


def test_robot_scene_places_every_mesh_where_pinocchio_says():
    robot = icub()
    rng = np.random.default_rng(0)
    s = robot.random_joints(rng)
    H = np.eye(4)
    H[:3, 3] = [0.1, -0.2, 0.6]
    html = robot_scene(robot, H, s, ground=False).to_html()
    commands = _decoded_commands(html)
    objects = [c for c in commands if c["type"] == "set_object"]
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}
    import pinocchio as pin

    geom = pin.buildGeomFromUrdf(robot.model, robot.urdf_path, pin.GeometryType.VISUAL, package_dirs=[robot.package_dir])
    gdata, data = geom.createData(), robot.new_data()
    pin.forwardKinematics(robot.model, data, robot.q_pin(H, s))
    pin.updateGeometryPlacements(robot.model, data, geom, gdata)
    assert len(objects) == geom.ngeoms
    for i, obj in enumerate(geom.geometryObjects):
        np.testing.assert_allclose(transforms[f"/meshcat/robot/{obj.name}"], gdata.oMg[i].homogeneous, atol=1e-6)


def test_animation_has_one_keyframe_per_sample():
    robot = icub()
    T = 5
    H = np.tile(np.eye(4), (T, 1, 1))
    S = np.zeros((T, 32))
    S[:, robot.joint_index("l_knee")] = np.linspace(0, -1, T)
    scene = robot_animation(robot, np.arange(T) * 0.1, H, S, ground=False)
    anim = [c for c in _decoded_commands(scene.to_html()) if c["type"] == "set_animation"]
    assert len(anim) == 1
    clip = anim[0]["animations"][0]["clip"]
    assert clip["fps"] == pytest.approx(10.0)
    assert all(len(track["keys"]) == T for track in clip["tracks"])
    with pytest.raises(ValueError, match="uniformly spaced"):
        robot_animation(robot, np.array([0, 0.1, 0.3, 0.4, 0.5]), H, S)
    with pytest.raises(ValueError, match="expected times"):
        robot_animation(robot, np.arange(T), H, S[:, :31])


def test_static_scene_errors_and_display(tmp_path):
    import meshcat.geometry as g

    scene = StaticScene()
    with pytest.raises(ValueError, match="scene path"):
        scene.set_object("", g.Box([1, 1, 1]))
    with pytest.raises(ValueError, match="rotation matrix"):
        scene.set_transform("x", np.diag([1.0, 1.0, -1.0, 1.0]))
    scene.set_object("x", g.Sphere(0.1))
    assert scene.save(tmp_path / "s.html").read_text().startswith("<!DOCTYPE html>")
    assert "<iframe" in scene.display().data


def test_cli(capsys, tmp_path):
    assert cli.main(["chapters"]) == 0
    lines = capsys.readouterr().out.splitlines()
    from adherent_lite.chapters import BOOK_DIR, CHAPTERS

    assert len(lines) == len(CHAPTERS)
    for chapter, line in zip(CHAPTERS, lines):  # written iff the notebook exists, else planned
        assert chapter.notebook in line
        assert line.startswith("written" if (BOOK_DIR / chapter.notebook).exists() else "planned")
    assert cli.main(["info"]) == 0
    assert "33.062 kg" in capsys.readouterr().out
    assert cli.main(["scene", str(tmp_path / "icub.html")]) == 0
    assert (tmp_path / "icub.html").stat().st_size > 1_000_000
    with pytest.raises(SystemExit):
        cli.main(["retarget", "--help"])
    assert "adherent-lite retarget" in capsys.readouterr().out
