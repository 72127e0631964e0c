"""URDF processing for PyBullet: zero inertias for frame links, lumping of fixed joints."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from adherent_lite.urdf import combine_inertias, lump_fixed_joints, sanitize_urdf_for_pybullet


def test_lumping_matches_pinocchio_on_a_toy_chain():
    """Fixed joints with rotated inertial frames are folded with the parallel-axis theorem."""
    text = """<robot name="toy">
      <link name="a"><inertial><origin xyz="0.1 0 0" rpy="0.3 0 0"/><mass value="2"/>
        <inertia ixx="0.1" ixy="0.01" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
      <joint name="f" type="fixed"><origin xyz="0 0.5 0" rpy="0 0 1.0"/><parent link="a"/><child link="b"/></joint>
      <link name="b"><inertial><origin xyz="0 0 0.2" rpy="0 0.5 0"/><mass value="1"/>
        <inertia ixx="0.05" ixy="0" ixz="0.01" iyy="0.06" iyz="0" izz="0.07"/></inertial>
        <collision><origin xyz="0 0 0"/><geometry><box size="1 1 1"/></geometry></collision></link>
      <joint name="r" type="revolute"><origin xyz="1 0 0"/><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="c"><inertial><origin xyz="0 0 0"/><mass value="1"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
    </robot>"""
    lumped = lump_fixed_joints(text)
    root = ET.fromstring(lumped)
    assert [l.get("name") for l in root.findall("link")] == ["a", "c"]
    assert root.find("joint").find("parent").get("link") == "a"
    assert root.find("link").find("collision") is not None
    full = pin.buildModelFromXML(text)
    lump = pin.buildModelFromXML(lumped)
    for model in (full, lump):  # pinocchio lumps fixed joints itself: both must give the same bodies
        assert model.nq == 1
    for i in range(full.njoints):
        np.testing.assert_allclose(lump.inertias[i].mass, full.inertias[i].mass)
        np.testing.assert_allclose(lump.inertias[i].lever, full.inertias[i].lever, atol=1e-12)
        np.testing.assert_allclose(lump.inertias[i].inertia, full.inertias[i].inertia, atol=1e-12)
        np.testing.assert_allclose(lump.jointPlacements[i].homogeneous, full.jointPlacements[i].homogeneous,
                                   atol=1e-12)
    with pytest.raises(ValueError, match="root element must be <robot>"):
        lump_fixed_joints("<link/>")


def test_combine_inertias_parallel_axis():
    m, c, I = combine_inertias([(2.0, np.array([0.0, 0.0, 1.0]), np.eye(3)), (2.0, np.array([0.0, 0.0, -1.0]), np.eye(3))])
    assert m == 4.0
    np.testing.assert_allclose(c, 0.0)
    np.testing.assert_allclose(I, np.diag([2 + 4.0, 2 + 4.0, 2.0]))


def test_sanitize_adds_zero_inertia_and_resolves_meshes():
    text = """<robot name="r"><link name="frame"/>
      <link name="body"><visual><geometry><mesh filename="package://pkg/m.stl"/></geometry></visual></link>
      <gazebo reference="body"/></robot>"""
    root = ET.fromstring(sanitize_urdf_for_pybullet(text, "/abs"))
    assert root.find("link[@name='frame']/inertial/mass").get("value") == "0"
    assert root.find(".//mesh").get("filename") == "/abs/pkg/m.stl"
    assert root.find("gazebo") is None
    with pytest.raises(ValueError, match="malformed URDF"):
        sanitize_urdf_for_pybullet("<robot><link></robot>", "/tmp")
