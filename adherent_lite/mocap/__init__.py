"""Human motion data (thesis §5.2): BVH and ADHERENT-log readers, skeleton maps onto the 13 WBGR
segments, mirroring, and the synthetic walking generator that stands in for the thesis dataset.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

>>> from adherent_lite.mocap import read_bvh, WBGR_SEGMENTS
>>> len(WBGR_SEGMENTS)
13
"""

from __future__ import annotations

import os
from pathlib import Path

from adherent_lite.mocap.adherent_log import adherent_dataset_files, read_adherent_log, write_adherent_log
from adherent_lite.mocap.bvh import BVHError, read_bvh
from adherent_lite.mocap.bvh_writer import write_bvh
from adherent_lite.mocap.clips import read_mocap_clip
from adherent_lite.mocap.mirror import mirror_motion
from adherent_lite.mocap.motion import HumanMotion
from adherent_lite.mocap.skeleton import (SEGMENT_MAPS, WBGR_SEGMENTS, SyntheticSkeleton, detect_segment_map,
                                          reference_orientations)

MOCAP_DIR_ENV_VAR = "ADHERENT_LITE_MOCAP"
CMU_CLIP = "cmu_131_01_start_walk_stop.bvh"


def shared_mocap_dir() -> Path | None:
    """The folder of real mocap clips, or None when there is none.

    ``$ADHERENT_LITE_MOCAP`` when set, else ``../shared/data/mocap`` next to the repository (where the
    project keeps the CMU clips it started from; the ones the book needs are copied, gzipped, in
    ``data/mocap/cmu/``).
    """
    override = os.environ.get(MOCAP_DIR_ENV_VAR)
    path = Path(override) if override else Path(__file__).resolve().parents[2].parent / "shared" / "data" / "mocap"
    return path if path.is_dir() else None


def synth_mocap_main(argv=None) -> int:
    """Entry point of ``adherent-lite synth-mocap`` (see :func:`adherent_lite.mocap.synth.synth_mocap_main`)."""
    from adherent_lite.mocap.synth import synth_mocap_main as main

    return main(argv)


__all__ = ["read_bvh", "write_bvh", "BVHError", "read_adherent_log", "write_adherent_log",
           "adherent_dataset_files", "mirror_motion", "HumanMotion", "WBGR_SEGMENTS", "SEGMENT_MAPS",
           "SyntheticSkeleton", "detect_segment_map", "reference_orientations", "shared_mocap_dir",
           "synth_mocap_main", "CMU_CLIP", "read_mocap_clip"]
