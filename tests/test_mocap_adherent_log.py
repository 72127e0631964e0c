"""The ADHERENT/Xsens YARP log reader, on files written by the project, checked against an
independent re-implementation of the original ADHERENT parsing rule."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from adherent_lite.mocap import WBGR_SEGMENTS, adherent_dataset_files, read_adherent_log, write_adherent_log
from adherent_lite.mocap.adherent_log import LINK_TAG
from adherent_lite.mocap.synth import generate_clip


@pytest.fixture(scope="module")
def clip():
    return generate_clip("forward", duration=5.0, seed=3)


def adherent_rule(line: str) -> dict:
    """The original pipeline's rule: split on the vLink tag, keep every second chunk, strip, read
    quaternion (and the Pelvis position) after the name and a status field."""
    chunks = line.split(LINK_TAG)[1:]
    chunks[-1] = chunks[-1].split("XsensSuit::vSJoint::")[0]
    out = {}
    for chunk in chunks[1::2]:
        info = chunk.strip('" ()').split()
        name = info[0].strip('"')
        out[name] = [float(v) for v in info[2:9 if name == "Pelvis" else 6]]
    return out


def test_round_trip_and_agreement_with_the_adherent_rule(tmp_path, clip):
    path = write_adherent_log(tmp_path / "data.log", clip.motion)
    m = read_adherent_log(path)
    assert m.names == WBGR_SEGMENTS and m.segment_map["T8"] == "T8"
    for seg in WBGR_SEGMENTS:
        np.testing.assert_allclose(m.orientation(seg), clip.motion.orientation(seg), atol=1e-8)
    np.testing.assert_allclose(m.position("Pelvis"), clip.motion.position("Pelvis"), atol=1e-8)
    assert np.all(np.isnan(m.position("Head")))
    np.testing.assert_allclose(m.t, clip.motion.t, atol=2e-6)
    first = path.read_text().splitlines()[7]
    rule = adherent_rule(first)
    for seg in WBGR_SEGMENTS:
        w, x, y, z = rule[seg][:4]
        R = Rotation.from_quat([x, y, z, w]).as_matrix()
        np.testing.assert_allclose(R, m.orientations[7, m.index(seg)], atol=1e-8)
    np.testing.assert_allclose(rule["Pelvis"][4:], m.position("Pelvis")[7], atol=1e-8)


def test_incomplete_and_empty_lines_are_skipped(tmp_path, clip):
    path = write_adherent_log(tmp_path / "data.log", clip.motion.slice(0, 10))
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace(f'("{LINK_TAG}Head" ("{LINK_TAG}Head"', '("XsensSuit::vLink::Neck" ("XsensSuit::vLink::Neck"')
    lines.insert(5, "")
    path.write_text("\n".join(lines) + "\n")
    m = read_adherent_log(path)
    assert m.n_frames == 9 and m.metadata["skipped_frames"] == 1


@pytest.mark.parametrize("old, new, message", [
    ("1 ", "1 abc", "timestamp must be a number"),
    ("Pelvis\" 1 ", "Pelvis\" 1 x", "non-numeric value"),
])
def test_malformed_lines_name_the_line(tmp_path, clip, old, new, message):
    path = write_adherent_log(tmp_path / "data.log", clip.motion.slice(0, 3))
    lines = path.read_text().splitlines()
    lines[1] = lines[1].replace(old if old != "1 " else lines[1].split()[1], new if old != "1 " else "abc", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=f"data.log:2: {message}"):
        read_adherent_log(path)


def test_bad_quaternion_and_missing_things(tmp_path, clip):
    path = write_adherent_log(tmp_path / "data.log", clip.motion.slice(0, 2))
    text = path.read_text().splitlines()
    parts = text[0].split(f'Pelvis" 1 ')
    text[0] = parts[0] + 'Pelvis" 1 2.0 ' + parts[1].split(" ", 1)[1]
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match="quaternion has norm"):
        read_adherent_log(path)
    with pytest.raises(FileNotFoundError):
        read_adherent_log(tmp_path / "missing.log")
    with pytest.raises(ValueError, match="must include 'Pelvis'"):
        read_adherent_log(path, segments=("T8",))
    (tmp_path / "junk.log").write_text("hello\n")
    with pytest.raises(ValueError, match="junk.log:1: no XsensSuit::vLink::"):
        read_adherent_log(tmp_path / "junk.log")


def test_dataset_listing(tmp_path, clip):
    (tmp_path / "mocap").mkdir()
    write_adherent_log(tmp_path / "mocap" / "forward.txt", clip.motion.slice(0, 2))
    (tmp_path / "mocap" / "notes.txt").write_text("not a log\n")
    assert [p.name for p in adherent_dataset_files(tmp_path)] == ["forward.txt"]
    with pytest.raises(FileNotFoundError):
        adherent_dataset_files(tmp_path / "absent")
