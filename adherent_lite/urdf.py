"""URDF text processing for PyBullet: explicit zero inertias and a correct lumping of fixed joints.

Taught in ``book/00_preface.ipynb``.

Two PyBullet pitfalls with the iCub v2.7 URDF (``docs/architecture.md`` §4):

1. PyPI's PyBullet gives every link without ``<inertial>`` a mass of 1 kg; iCubGazeboV2_7 has 175
   such frame links, so a naive load weighs ~208 kg. :func:`sanitize_urdf_for_pybullet` writes
   explicit zero inertias, resolves ``package://`` mesh paths and drops Gazebo-only tags.
2. Loading with ``URDF_MERGE_FIXED_LINKS`` still gives the *wrong* dynamics: PyBullet's merge (``UrdfParser::
mergeFixedLinks``; bullet3 PR #4683) resets a link's inertial origin to the link frame the first time a
fixed child is merged into it, ignores the children's inertial origins the same way and drops the
orientation of the merged inertia tensor. On iCub that moves the base CoM by 5 cm, the upper-leg CoM
by 8 cm, the hand CoM by 7 cm, and the whole-body CoM by ~1.6 cm with respect to pinocchio.

:func:`lump_fixed_joints` does the merge itself on the URDF text: every fixed child is folded into
its parent (mass, CoM and full inertia tensor combined with the parallel-axis theorem, inertial
rotations included), its visuals and collisions moved into the parent frame, and its children
re-attached with composed origins. The result has only the 32 revolute joints, so PyBullet loads it
without any merging and with ``URDF_USE_INERTIA_FROM_FILE`` reads exactly pinocchio's lumped link
inertias (tests/test_envs_push_recovery.py compares every link).

>>> text = '''<robot name="r">
...   <link name="a"><inertial><origin xyz="0 0 0"/><mass value="1"/>
...     <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
...   <joint name="f" type="fixed"><origin xyz="1 0 0"/><parent link="a"/><child link="b"/></joint>
...   <link name="b"><inertial><origin xyz="0 0 0"/><mass value="1"/>
...     <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
... </robot>'''
>>> import xml.etree.ElementTree as ET
>>> link = ET.fromstring(lump_fixed_joints(text)).find("link")
>>> link.find("inertial/origin").get("xyz"), link.find("inertial/mass").get("value")
('0.5 0 0', '2')
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from adherent_lite.rigid import axis_rotation


def _parse_robot(urdf_text: str):
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise ValueError(f"malformed URDF: {err}") from err
    if root.tag != "robot":
        raise ValueError(f"URDF root element must be <robot>; got <{root.tag}>")
    return root


def _rpy_matrix(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = R_z(yaw) R_y(pitch) R_x(roll)."""
    r, p, y = rpy
    return axis_rotation("z", y) @ axis_rotation("y", p) @ axis_rotation("x", r)


def _matrix_rpy(R) -> tuple[float, float, float]:
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-12:
        return float(np.arctan2(R[2, 1], R[2, 2])), pitch, float(np.arctan2(R[1, 0], R[0, 0]))
    return 0.0, pitch, float(np.arctan2(-R[0, 1], R[1, 1]))  # gimbal lock: put all yaw in z


def _origin(element) -> np.ndarray:
    """4x4 transform of an element's <origin> (identity when absent)."""
    H = np.eye(4)
    o = None if element is None else element.find("origin")
    if o is not None:
        H[:3, 3] = [float(v) for v in o.get("xyz", "0 0 0").split()]
        H[:3, :3] = _rpy_matrix([float(v) for v in o.get("rpy", "0 0 0").split()])
    return H


def _fmt(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _set_origin(element, H) -> None:
    o = element.find("origin")
    if o is None:
        o = ET.Element("origin")
        element.insert(0, o)
    o.set("xyz", _fmt(H[:3, 3]))
    o.set("rpy", _fmt(_matrix_rpy(H[:3, :3])))


def _inertial(link) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, CoM in the link frame, 3x3 inertia about the CoM in link axes) of a <link>."""
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    mass = float(inertial.find("mass").get("value"))
    H = _origin(inertial)
    i = inertial.find("inertia")
    g = {k: float(i.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    R = H[:3, :3]
    return mass, H[:3, 3], R @ I @ R.T


def _write_inertial(link, mass, com, I) -> None:
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz=_fmt(com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{mass:.17g}")
    ET.SubElement(inertial, "inertia", ixx=f"{I[0, 0]:.17g}", ixy=f"{I[0, 1]:.17g}", ixz=f"{I[0, 2]:.17g}",
                  iyy=f"{I[1, 1]:.17g}", iyz=f"{I[1, 2]:.17g}", izz=f"{I[2, 2]:.17g}")
    link.insert(0, inertial)


def combine_inertias(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Lump rigid bodies ``[(mass, com (3,), inertia about com (3, 3)), ...]`` given in one frame.

    Returns the total mass, CoM and inertia about that CoM (parallel-axis theorem).

    >>> m, c, I = combine_inertias([(1.0, np.array([1.0, 0, 0]), np.zeros((3, 3))),
    ...                             (1.0, np.array([-1.0, 0, 0]), np.zeros((3, 3)))])
    >>> m, c.tolist(), np.diag(I).tolist()
    (2.0, [0.0, 0.0, 0.0], [0.0, 2.0, 2.0])
    """
    mass = sum(m for m, _, _ in parts)
    if mass <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, I in parts:
        d = c - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def lump_fixed_joints(urdf_text: str) -> str:
    """Fold every fixed-joint child link into its parent (see the module notes); returns URDF text.

    Raises ValueError for text that is not a URDF ``<robot>`` or whose fixed joints name missing links.
    """
    root = _parse_robot(urdf_text)
    links = {link.get("name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    children_of: dict[str, list] = {}
    for j in joints:
        children_of.setdefault(j.find("parent").get("link"), []).append(j)
    fixed = [j for j in joints if j.get("type") == "fixed"]
    # Merge deepest first: a fixed child is folded only once its own fixed children are inside it.
    depth: dict[str, int] = {}
    parent_of = {j.find("child").get("link"): j.find("parent").get("link") for j in joints}

    def level(name: str) -> int:
        if name not in depth:
            depth[name] = 0 if name not in parent_of else 1 + level(parent_of[name])
        return depth[name]

    for j in sorted(fixed, key=lambda j: -level(j.find("child").get("link"))):
        parent_name, child_name = j.find("parent").get("link"), j.find("child").get("link")
        if parent_name not in links or child_name not in links:
            raise ValueError(f"fixed joint {j.get('name')!r} links {parent_name!r} -> {child_name!r}: link missing")
        parent, child = links[parent_name], links[child_name]
        T = _origin(j)
        m_p, c_p, I_p = _inertial(parent)
        m_c, c_c, I_c = _inertial(child)
        R = T[:3, :3]
        _write_inertial(parent, *combine_inertias([(m_p, c_p, I_p), (m_c, R @ c_c + T[:3, 3], R @ I_c @ R.T)]))
        for tag in ("visual", "collision"):
            for element in child.findall(tag):
                _set_origin(element, T @ _origin(element))
                parent.append(element)
        for grandchild in children_of.get(child_name, []):
            grandchild.find("parent").set("link", parent_name)
            _set_origin(grandchild, T @ _origin(grandchild))
            children_of.setdefault(parent_name, []).append(grandchild)
        children_of[parent_name].remove(j)
        root.remove(j)
        root.remove(child)
        del links[child_name]
    return ET.tostring(root, encoding="unicode")


def sanitize_urdf_for_pybullet(urdf_text: str, package_dir: str) -> str:
    """Give links without ``<inertial>`` an explicit zero one, resolve ``package://`` mesh paths to
    ``package_dir`` and drop Gazebo-only tags (pitfall 1 above). Returns URDF text.

    Raises ValueError for text that is not a URDF ``<robot>`` document.
    """
    root = _parse_robot(urdf_text)
    for link in root.findall("link"):
        if link.find("inertial") is None:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            mesh.set("filename", os.path.join(package_dir, filename[len("package://"):]))
    for tag in ("gazebo", "transmission"):
        for element in root.findall(tag):
            root.remove(element)
    return ET.tostring(root, encoding="unicode")


def pybullet_ready_urdf(urdf_text: str, package_dir: str) -> str:
    """Both fixes: :func:`sanitize_urdf_for_pybullet`, then :func:`lump_fixed_joints`.

    The result has only the movable joints; load it with ``URDF_USE_INERTIA_FROM_FILE`` and *without*
    ``URDF_MERGE_FIXED_LINKS``.
    """
    return lump_fixed_joints(sanitize_urdf_for_pybullet(urdf_text, package_dir))
