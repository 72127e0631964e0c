"""Tests of adherent_lite.mann.dataset: contiguous splits, train-only statistics, the minutes table, the cache."""

import time

import numpy as np
import pytest

from adherent_lite.mann import dataset as D
from adherent_lite.mann.features import WINDOW_OFFSETS, build_features
from adherent_lite.mocap.synth import VERSION as SYNTH_VERSION

SMALL = dict(scale=0.02, block_seconds=10.0, test_fraction=0.3, progress=False)
REAL = (("cmu_08_01_walk_daz", "forward", "train"), ("cmu_07_01_walk_daz", "forward", "test"))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A small dataset (2 % of Table 5.1, two real clips) in a private cache; and its build time."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ADHERENT_LITE_CACHE", str(tmp_path_factory.mktemp("cache")))
        mp.setattr(D, "REAL_CLIPS", REAL)
        start = time.perf_counter()
        ds = D.build_dataset(**SMALL)
        seconds = time.perf_counter() - start
        start = time.perf_counter()
        again = D.build_dataset(**SMALL)
        load_seconds = time.perf_counter() - start
        rebuilt = D.build_dataset(**SMALL, rebuild=True)  # from the cached trajectories
        yield ds, again, rebuilt, seconds, load_seconds


def test_every_clip_and_its_mirror_are_there(built):
    ds = built[0]
    names = [c.name for c in ds.clips]
    assert len(names) == 2 * (5 + len(REAL)) and len(set(names)) == len(names)
    assert {c.category for c in ds.clips if c.source == "synthetic"} == {"forward", "backward", "side", "diagonal",
                                                                         "mixed"}
    for c in ds.clips:
        if not c.mirrored:
            mirror = ds.clips[names.index(c.name + "_mirror")]
            assert (mirror.frames, mirror.category, mirror.source) == (c.frames, c.category, c.source)
    assert ds.X.shape[1:] == (137,) and ds.Y.shape[1:] == (101,) and ds.X.dtype == np.float32
    assert np.all(np.isfinite(ds.X)) and np.all(np.isfinite(ds.Y))


def test_rows_are_the_features_of_their_frames(built):
    ds = built[0]
    k = [c.name for c in ds.clips].index(f"synthetic_v{SYNTH_VERSION}_mixed_seed0_37s")
    traj = ds.trajectory(ds.clips[k].name)
    X, Y = build_features(traj)
    rows = ds.clip == k
    np.testing.assert_allclose(ds.X[rows], X[ds.frame[rows] + WINDOW_OFFSETS[0]], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ds.Y[rows], Y[ds.frame[rows] + WINDOW_OFFSETS[0]], rtol=1e-6, atol=1e-6)


def test_splits_are_contiguous_and_windows_never_cross_them(built):
    ds = built[0]
    assert 0 < ds.test.sum() < len(ds.test)
    span = WINDOW_OFFSETS[-1] + 1 - WINDOW_OFFSETS[0]  # frames a sample's window (and the next one's) covers
    for k, c in enumerate(ds.clips):
        rows = ds.clip == k
        train, test = ds.frame[rows & ~ds.test], ds.frame[rows & ds.test]
        if train.size and test.size:
            assert np.min(np.abs(train[:, None] - test[None, :])) > span  # disjoint windows
        for split in (train, test):  # each split is a few contiguous runs of >= one block (or the clip)
            if split.size:
                runs = np.split(split, np.flatnonzero(np.diff(split) > 1) + 1)
                assert all(len(r) >= min(10 * 60, c.frames) - span for r in runs)


def test_mirrors_and_real_clips_keep_their_split(built):
    ds = built[0]
    names = [c.name for c in ds.clips]
    for k, c in enumerate(ds.clips):
        if c.mirrored:
            continue
        m = names.index(c.name + "_mirror")
        np.testing.assert_array_equal(ds.block[ds.clip == k], ds.block[ds.clip == m])
        np.testing.assert_array_equal(ds.test[ds.clip == k], ds.test[ds.clip == m])
    for stem, _, split in REAL:
        for name in (stem, stem + "_mirror"):
            assert np.all(ds.test[ds.clip == names.index(name)] == (split == "test"))


def test_statistics_come_from_the_train_split_only(built):
    ds = built[0]
    x_mean, x_std, y_mean, y_std = ds.statistics()
    train = ~ds.test
    np.testing.assert_allclose(x_mean, ds.X[train].astype(float).mean(0), atol=1e-9)
    np.testing.assert_allclose(y_std, ds.Y[train].astype(float).std(0), atol=1e-9)
    poisoned = D.MannDataset(**{**ds.__dict__, "X": np.where(ds.test[:, None], 1e6, ds.X).astype(np.float32)})
    np.testing.assert_array_equal(poisoned.statistics()[0], x_mean)
    assert np.all(x_std[[5, 17]] == 0.0)  # the current point of P is L's origin: constant


def test_minutes_table(built):
    ds = built[0]
    table = ds.minutes_table()
    assert sum(r["train_samples"] + r["test_samples"] for r in table) == len(ds.X)
    forward = next(r for r in table if (r["source"], r["category"]) == ("synthetic", "forward"))
    clip = next(c for c in ds.clips if c.category == "forward" and c.source == "synthetic" and not c.mirrored)
    assert forward["minutes"] == pytest.approx(clip.frames / 3600) and forward["datapoints"] == clip.frames
    assert forward["minutes"] == pytest.approx(0.02 * 8.2, abs=1 / 60)  # Table 5.1 forward × scale
    real = next(r for r in table if r["source"] == "cmu")
    assert real["train_samples"] > 0 and real["test_samples"] > 0


def test_built_once_then_loaded_and_deterministic(built):
    ds, again, rebuilt, seconds, load_seconds = built
    assert load_seconds < 0.2 * seconds
    for a in (again, rebuilt):
        np.testing.assert_array_equal(a.X, ds.X)
        np.testing.assert_array_equal(a.test, ds.test)
        assert a.clips == ds.clips


def test_save_load_and_bad_files(built, tmp_path):
    ds = built[0]
    back = D.MannDataset.load(ds.save(tmp_path / "ds.npz"))
    np.testing.assert_array_equal(back.Y, ds.Y)
    assert back.clips == ds.clips and back.settings == ds.settings
    np.savez(tmp_path / "other.npz", X=np.zeros(3))
    with pytest.raises(ValueError, match="not a MannDataset file"):
        D.MannDataset.load(tmp_path / "other.npz")


def test_bad_arguments_give_clear_errors(built):
    ds = built[0]
    with pytest.raises(ValueError, match="split must be one of"):
        ds.split("validation")
    with pytest.raises(ValueError, match="no clip"):
        ds.trajectory("nope")
    with pytest.raises(ValueError, match="block_seconds"):
        D.build_dataset(block_seconds=5.0)
    with pytest.raises(ValueError, match="test_fraction"):
        D.build_dataset(test_fraction=0.9)
    with pytest.raises(ValueError, match="scale"):
        D.build_dataset(scale=0.0)
    X, Y = ds.split("test", source="cmu")
    assert len(X) == np.sum(ds.mask("test") & ds.mask(source="cmu"))


# --- the crouching dataset (thesis §6.3.1, Table 6.1; head block of Eqs. 6.3.1/6.3.2) ------------------


@pytest.fixture(scope="module")
def crouching(tmp_path_factory):
    """2 % of Tables 5.1 + 6.1, synthetic only, with the head block, in a private cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ADHERENT_LITE_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield D.build_dataset(**SMALL, crouching=True, real=False)


def test_crouching_dataset_has_both_tables_and_the_head_block(crouching):
    ds = crouching
    assert ds.X.shape[1:] == (161,) and ds.Y.shape[1:] == (113,) and ds.crouch.shape == (len(ds.X),)
    assert sum(c.crouched for c in ds.clips) == 10 and len(ds.clips) == 20
    crouched_rows = np.array([c.crouched for c in ds.clips])[ds.clip]
    assert np.all(ds.crouch[~crouched_rows] == 0.0) and np.mean(ds.crouch[crouched_rows] > 0.5) > 0.2
    names = [c.name for c in ds.clips]
    for k, c in enumerate(ds.clips):
        if c.crouched and not c.mirrored:
            np.testing.assert_array_equal(ds.crouch[ds.clip == k], ds.crouch[ds.clip == names.index(c.name + "_mirror")])
            traj = ds.trajectory(c.name)
            X, Y = build_features(traj, head=True)
            rows = ds.clip == k
            np.testing.assert_allclose(ds.X[rows], X[ds.frame[rows] + WINDOW_OFFSETS[0]], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(ds.Y[rows], Y[ds.frame[rows] + WINDOW_OFFSETS[0]], rtol=1e-6, atol=1e-6)
    assert ds.settings["crouching"] is True


def test_crouching_table_6_1_analogue(crouching):
    from adherent_lite.mocap.synth import TABLE_6_1_MINUTES, generate_clip

    table = crouching.minutes_table()
    assert {(r["category"], r["crouched"]) for r in table} == {(k, c) for k in TABLE_6_1_MINUTES for c in (False, True)}
    forward = next(r for r in table if (r["category"], r["crouched"]) == ("forward", True))
    clip = next(c for c in crouching.clips if c.crouched and c.category == "forward" and not c.mirrored)
    seconds = clip.frames / 60
    assert forward["minutes"] == pytest.approx(max(6.0, 60 * 0.02 * 3.8) / 60, abs=1 / 600)
    assert forward["transitions"] == generate_clip("forward", seconds, seed=0, crouched=True).n_transitions
    mixed = next(r for r in table if (r["category"], r["crouched"]) == ("mixed", True))
    assert mixed["transitions"] >= 1
    assert all(r["transitions"] == 0 for r in table if not r["crouched"])


def test_crouching_split_rules_and_statistics(crouching):
    ds = crouching
    assert 0 < ds.test.sum() < len(ds.test)
    names = [c.name for c in ds.clips]
    for k, c in enumerate(ds.clips):
        if not c.mirrored:
            np.testing.assert_array_equal(ds.test[ds.clip == k], ds.test[ds.clip == names.index(c.name + "_mirror")])
    x_mean = ds.statistics()[0]
    np.testing.assert_allclose(x_mean, ds.X[~ds.test].astype(float).mean(0), atol=1e-9)


def test_head_targets_of_the_crouch_button(crouching, built, tmp_path):
    from adherent_lite.mann.features import CURRENT, HEAD_LAYOUT

    targets = crouching.head_targets()
    # hand-computed from the rows: train, walking, crouch level > 0.5 vs <= 0.5
    X = crouching.X.astype(float)
    speed = np.hypot(*HEAD_LAYOUT.points(X[:, HEAD_LAYOUT.x["V"]])[:, CURRENT].T)
    rows = ~crouching.test & (speed > 0.1) & (crouching.crouch > 0.5)
    np.testing.assert_allclose(targets["crouched"], [X[rows, CURRENT].mean(), X[rows, 12 + CURRENT].mean()], atol=1e-9)
    np.testing.assert_allclose(targets["difference"], targets["crouched"] - targets["upright"])
    assert targets["difference"][1] < -0.1 and targets["difference"][0] < -0.05  # lower and leaning forward
    with pytest.raises(ValueError, match="crouching dataset"):
        built[0].head_targets()
    back = D.MannDataset.load(crouching.save(tmp_path / "c.npz"))
    np.testing.assert_array_equal(back.crouch, crouching.crouch)
    assert back.clips == crouching.clips
    with pytest.raises(TypeError, match="crouching must be True or False"):
        D.build_dataset(crouching="yes")


def test_the_retargeting_cache_is_keyed_on_the_motion(tmp_path, monkeypatch):
    """A changed motion under the same clip name (e.g. an edited generator) is retargeted again, never
    read from the stale cache; the same motion is read back."""
    from adherent_lite.mann import sources
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.robots import icub

    calls = []
    from adherent_lite.retarget import retarget as real_retarget

    def counting(motion, robot, progress=None):
        calls.append(motion.n_frames)
        return real_retarget(motion, robot, progress=progress)

    monkeypatch.setattr("adherent_lite.retarget.retarget", counting)

    def source(seed):
        clip = generate_clip("forward", 4.0, seed=seed)
        return sources.MotionSource("clip", "synthetic", "forward", False, None,
                                    lambda: (clip.motion, {"stops": 0, "transitions": 0, "crouch": [0.0]}))

    robot = icub()
    first = sources.retargeted_pair(source(0), tmp_path, robot)
    assert len(calls) == 2  # the clip and its mirror
    again = sources.retargeted_pair(source(0), tmp_path, robot)
    assert len(calls) == 2 and np.array_equal(again[0].joint_positions, first[0].joint_positions)
    assert again[2]["digest"] == sources.motion_digest(generate_clip("forward", 4.0, seed=0).motion)
    changed = sources.retargeted_pair(source(1), tmp_path, robot)
    assert len(calls) == 4 and not np.array_equal(changed[0].joint_positions, first[0].joint_positions)
