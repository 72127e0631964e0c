"""Writing a :class:`~adherent_lite.mocap.motion.HumanMotion` as a BVH file (the format is described
in :mod:`adherent_lite.mocap.bvh`, whose reader reads these files back to the same poses).

Taught in ``book/07_mocap_and_retargeting.ipynb``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_choice, as_positive
from adherent_lite.mocap.bvh import AXIS_MAPS
from adherent_lite.mocap.motion import HumanMotion


def write_bvh(path: str | os.PathLike, motion: HumanMotion, rotation_order: str = "ZXY",
              units: float = 1.0, up: str = "y", decimals: int = 5) -> Path:
    """Write ``motion`` as a BVH file (Y-up by default) and return the path.

    The hierarchy is ``motion.names``/``parents``/``offsets`` (end sites become ``End Site``
    blocks); the root gets 6 channels (position, then rotations in ``rotation_order``), the other
    joints 3 rotation channels. Local rotations are ᵖR_j = ᴵR_pᵀ ᴵR_j, decomposed into intrinsic
    Euler angles (scipy ``Rotation.as_euler`` with upper-case axes). ``units`` is metres per file
    unit (0.01 writes centimetres). :func:`read_bvh` reads the file back to the same poses.
    """
    from scipy.spatial.transform import Rotation

    if sorted(rotation_order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation_order must be a permutation of 'XYZ'; got {rotation_order!r}")
    as_choice(up, "up", tuple(AXIS_MAPS))
    units = as_positive(units, "units")
    if not np.all(np.isfinite(motion.offsets)):
        raise ValueError("motion has no skeleton offsets (e.g. read from an ADHERENT log); cannot write BVH")
    J = motion.n_segments
    end = motion.is_end_site
    if np.any(end[motion.parents[motion.parents >= 0]]):
        raise ValueError("an end site cannot have children")
    P = AXIS_MAPS[up]
    R_world = P.T @ motion.orientations @ P  # file axes
    local = R_world.copy()
    for j, p in enumerate(motion.parents):
        if p >= 0:
            local[:, j] = np.swapaxes(R_world[:, p], -1, -2) @ R_world[:, j]
    joints = [j for j in range(J) if not end[j]]
    angles = {j: Rotation.from_matrix(local[:, j]).as_euler(rotation_order, degrees=True) for j in joints}
    offsets = motion.offsets @ P / units
    root_position = motion.positions[:, 0] @ P / units
    children = {j: [k for k in range(J) if motion.parents[k] == j] for j in range(J)}
    fmt = f"{{:.{int(decimals)}f}}"
    out: list[str] = ["HIERARCHY"]
    rot_channels = " ".join(f"{a}rotation" for a in rotation_order)

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        if end[j]:
            out.append(f"{pad}End Site")
        else:
            out.append(f"{pad}{'ROOT' if motion.parents[j] < 0 else 'JOINT'} {motion.names[j]}")
        out.append(pad + "{")
        out.append(pad + "\tOFFSET " + " ".join(fmt.format(v) for v in offsets[j]))
        if not end[j]:
            if motion.parents[j] < 0:
                out.append(pad + "\tCHANNELS 6 Xposition Yposition Zposition " + rot_channels)
            else:
                out.append(pad + "\tCHANNELS 3 " + rot_channels)
        for k in children[j]:
            emit(k, depth + 1)
        out.append(pad + "}")

    roots = [j for j in range(J) if motion.parents[j] < 0]
    if roots != [0]:
        raise ValueError("BVH needs exactly one root, the first segment")
    emit(0, 0)
    dt = float(np.mean(np.diff(motion.t))) if motion.n_frames > 1 else 1.0 / 60.0
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {dt:.8f}"]
    order = []  # channel blocks in hierarchy (depth-first) order, as emitted above

    def collect(j: int) -> None:
        if not end[j]:
            order.append(j)
        for k in children[j]:
            collect(k)

    collect(0)
    blocks = [root_position] + [angles[j] for j in order]
    table = np.concatenate(blocks, axis=1)
    table = np.where(np.abs(table) < 0.5 * 10.0 ** -decimals, 0.0, table)  # no "-0.00000"
    line_fmt = " ".join([fmt] * table.shape[1])
    out += [line_fmt.format(*row) for row in table]
    path = Path(path)
    path.write_text("\n".join(out) + "\n")
    return path
