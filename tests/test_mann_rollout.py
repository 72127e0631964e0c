"""Rollout fine-tuning of the MANN: sequences within a clip and split, the fed-back joint state
equals the network's own physical prediction, T = 1 is the one-step loss, resume = uninterrupted."""

import numpy as np
import pytest
import torch

from adherent_lite.mann.features import LAYOUT
from adherent_lite.mann.model import MANN
from adherent_lite.mann.rollout import (CHECKPOINT, finetune_rollout, joint_feedback, rollout_loss,
                                        sequence_starts)

ARCH = dict(n_experts=2, hidden=(16, 16), gating_hidden=(4, 4))


def tiny_model(seed=0):
    torch.manual_seed(seed)
    model = MANN(**ARCH)
    rng = np.random.default_rng(seed)
    model.set_normalization(rng.normal(size=137), rng.uniform(0.5, 2, 137), rng.normal(size=101),
                            rng.uniform(0.5, 2, 101))
    return model.eval()


def tiny_data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 137)), rng.normal(size=(n, 101))


def test_sequence_starts_stay_in_one_clip_one_split_and_consecutive_frames():
    clip = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    frame = np.array([50, 51, 52, 60, 61, 50, 51, 52, 53, 54, 55])
    test = np.array([0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1], bool)
    assert sequence_starts(clip, frame, test, 3).tolist() == [0, 5]        # 1–3 jump frames, 3–5 change clip
    assert sequence_starts(clip, frame, test, 2).tolist() == [0, 1, 3, 5, 6]
    assert sequence_starts(clip, frame, test, 3, "test").tolist() == [8]
    assert sequence_starts(clip, frame, test, 1).tolist() == list(np.flatnonzero(~test))
    assert sequence_starts(clip, frame, test, 20).size == 0
    with pytest.raises(ValueError, match="one length"):
        sequence_starts(clip, frame[:-1], test, 2)
    with pytest.raises(ValueError, match="split"):
        sequence_starts(clip, frame, test, 2, "val")
    with pytest.raises(ValueError, match="steps"):
        sequence_starts(clip, frame, test, 0)


def test_one_step_is_the_plain_loss_and_the_fed_back_state_is_the_physical_prediction():
    model = tiny_model()
    X, Y = tiny_data(4)
    x = model.normalize_x(X)
    y = (torch.from_numpy(Y.astype(np.float32)) - model.y_mean) / model.y_std
    with torch.no_grad():
        assert torch.allclose(rollout_loss(model, x[:, None], y[:, None]), torch.mean((model(x) - y) ** 2))
        # two steps: the second input holds the first physical prediction's s, s_dot
        seq_x, seq_y = x[None, :2], y[None, :2]
        expected_x2 = X[1].copy()
        first = model.predict(X[:1])[0]
        expected_x2[LAYOUT.x["s_prev"]], expected_x2[LAYOUT.x["s_dot_prev"]] = first[LAYOUT.y["s"]], first[LAYOUT.y["s_dot"]]
        second = model(model.normalize_x(expected_x2[None]))
        expected = (torch.mean((model(x[:1]) - y[:1]) ** 2) + torch.mean((second - y[1:2]) ** 2)) / 2
        assert torch.allclose(rollout_loss(model, seq_x, seq_y), expected, rtol=1e-5)
    xc, yc, scale, offset = joint_feedback(model)
    assert len(xc) == len(yc) == 64 and xc[0] == LAYOUT.x["s_prev"].start and yc[0] == LAYOUT.y["s"].start


def test_finetuning_lowers_the_rollout_loss_is_seeded_and_resumes(tmp_path):
    X, Y = tiny_data()
    Y[:, LAYOUT.y["s"]] = X[:, LAYOUT.x["s_prev"]] * 0.5  # a joint state the network can learn to carry
    starts = np.arange(len(X) - 8)

    def run(updates, resume=False, out=None, model=None):
        return finetune_rollout(model or tiny_model(), X, Y, starts, steps=8, updates=updates, batch_size=8, lr=1e-3,
                                val_starts=starts, seed=3, out_dir=out, resume=resume, log_every=10, progress=False)

    full = run(40)
    h = full.rollout_history
    assert h.updates == [10, 20, 30, 40] and h.val_loss[-1] < h.val_loss[0]
    again = run(40)
    assert all(torch.equal(a, b) for a, b in zip(full.state_dict().values(), again.state_dict().values()))
    run(20, out=tmp_path)
    assert (tmp_path / CHECKPOINT).exists()
    resumed = run(40, resume=True, out=tmp_path)
    assert all(torch.allclose(a, b) for a, b in zip(full.state_dict().values(), resumed.state_dict().values()))
    assert resumed.metadata["rollout_stages"][-1]["steps"] == 8
    from adherent_lite.mann.rollout import model_from_checkpoint

    tiny_model().save(tmp_path / "base.pt", metadata={"epochs": 3})
    exported = model_from_checkpoint(tmp_path / "base.pt", tmp_path)
    assert all(torch.equal(a, b) for a, b in zip(resumed.state_dict().values(), exported.state_dict().values()))
    stage = exported.metadata["rollout_stages"][-1]
    assert exported.metadata["epochs"] == 3 and stage["updates_done"] == 40 and stage["lr"] == 1e-3
    with pytest.raises(ValueError, match="another architecture"):
        bad = MANN(n_experts=3, hidden=(16, 16), gating_hidden=(4, 4))
        bad.save(tmp_path / "bad.pt")
        model_from_checkpoint(tmp_path / "bad.pt", tmp_path)


def test_bad_input(tmp_path):
    X, Y = tiny_data()
    model = tiny_model()
    with pytest.raises(ValueError, match="residual"):
        joint_feedback(MANN(residual=[[LAYOUT.y["s"].start, LAYOUT.x["s_prev"].start]], **ARCH))
    with pytest.raises(ValueError, match="137 -> 101"):
        joint_feedback(MANN(input_size=5, output_size=3, **ARCH))
    with pytest.raises(ValueError, match="empty"):
        finetune_rollout(model, X, Y, [], steps=4, updates=1)
    with pytest.raises(ValueError, match="starts"):
        finetune_rollout(model, X, Y, [len(X) - 2], steps=4, updates=1)
    with pytest.raises(ValueError, match=r"\(N, 137\)"):
        finetune_rollout(model, X[:, :100], Y, [0], steps=4, updates=1)
    with pytest.raises(ValueError, match="NaN|finite"):
        finetune_rollout(model, np.full_like(X, np.nan), Y, [0], steps=4, updates=1)
    with pytest.raises(FileNotFoundError):
        finetune_rollout(model, X, Y, [0], steps=4, updates=1, out_dir=tmp_path, resume=True)
    with pytest.raises(TypeError, match="MANN"):
        finetune_rollout("model", X, Y, [0])
    with pytest.raises(ValueError, match="sequences"):
        rollout_loss(model, torch.zeros(2, 137), torch.zeros(2, 101))


def test_cli_finetunes_a_saved_model_on_the_chapter_dataset(tmp_path, monkeypatch, capsys):
    import adherent_lite.mann.dataset as dataset
    from adherent_lite.cli import main
    from adherent_lite.mann.model import load_mann

    X, Y = tiny_data(80)
    calls = []

    class Fake:
        clip, frame = np.repeat([0, 1], 40), np.tile(np.arange(40), 2)
        test = np.repeat([False, True], 40)

    Fake.X, Fake.Y = X, Y
    monkeypatch.setattr(dataset, "build_dataset", lambda **kw: calls.append(kw) or Fake())
    tiny_model().save(tmp_path / "start.pt", metadata={"initial_joints": [0.0] * 32})
    out = tmp_path / "run"
    assert main(["finetune-mann", "--model", str(tmp_path / "start.pt"), "--out", str(out), "--steps", "4",
                 "--updates", "3", "--batch-size", "2", "--quiet"]) == 0
    assert calls == [{"seed": 0, "scale": 1.0, "crouching": False, "progress": False}]
    model = load_mann(out / "mann.pt")
    assert model.metadata["initial_joints"] == [0.0] * 32 and model.metadata["rollout_stages"][-1]["updates"] == 3
    assert "finetune-mann" in model.metadata["finetune_command"] and "3 updates" in capsys.readouterr().out


@pytest.fixture(scope="module")
def one_clip_dataset(tmp_path_factory):
    """A MannDataset of one retargeted synthetic clip (8 s of forward walking), saved where
    ``trajectory`` finds it."""
    from adherent_lite.mann.dataset import ClipInfo, MannDataset
    from adherent_lite.mann.features import build_features, feature_frames
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    folder = tmp_path_factory.mktemp("trajectories")
    traj = retarget(generate_clip("forward", 8.0, seed=2).motion, icub(), progress=False)
    traj.save(folder / "clip.npz")
    X, Y = build_features(traj)
    frames = feature_frames(traj.n_frames)
    n = len(frames)
    return MannDataset(X.astype(np.float32), Y.astype(np.float32), np.zeros(n, int), frames, np.zeros(n, int),
                       np.zeros(n, bool), (ClipInfo("clip", "synthetic", "forward", False, traj.n_frames, 0),),
                       {"trajectory_dir": str(folder)}), traj


def clip_future(gen, x, row):
    """The user's u of a closed-loop step driven by the clip: its recorded future P, D, V."""
    from adherent_lite.mann.features import CURRENT
    from adherent_lite.mann.joystick import DesiredTrajectory

    return DesiredTrajectory(*(LAYOUT.points(x[LAYOUT.x[b]])[CURRENT + 1:] for b in ("P", "D", "V")), 0.0, False)


def explicit_loop_loss(model, ds, traj, rows, drivers):
    """The oracle of ClosedLoop.loss: for each sequence of ``rows``, a generator restarted by
    from_recording at its first frame and stepped by hand, ``drivers[i](gen, x, row)`` giving the u
    of each step; the fed-back joint state is the previous (unclipped) prediction."""
    from adherent_lite.mann.generator import TrajectoryGenerator

    expected = 0.0
    steps = rows.shape[1] - 1
    for seq, desired in zip(rows, drivers):
        gen = TrajectoryGenerator.from_recording(model, traj, int(ds.frame[seq[0]]))
        pred = None
        for t in range(1, steps + 1):
            r = seq[t - 1]
            xt = gen.prepare(desired=desired(gen, ds.X[r].astype(float), r))
            if pred is not None:
                xt[LAYOUT.x["s_prev"]], xt[LAYOUT.x["s_dot_prev"]] = pred[LAYOUT.y["s"]], pred[LAYOUT.y["s_dot"]]
            pred = model.predict(xt)
            expected += np.mean(((pred - ds.Y[seq[t]]) / model.y_std.numpy()) ** 2) / (steps * len(rows))
            gen.advance(pred)
    return expected


def test_closed_loop_steps_are_the_generator_driven_by_the_clip(one_clip_dataset):
    """Each closed-loop input is the one a generator restarted at the row's frame builds when given
    the clip's future; the fed-back joint state is the previous (unclipped) prediction, so the
    loss is the one of an explicit loop over from_recording generators."""
    from adherent_lite.mann.closed_loop import ClosedLoop

    ds, traj = one_clip_dataset
    model = tiny_model()
    model.set_normalization(*(a.astype(np.float64) for a in (ds.X.mean(0), ds.X.std(0), ds.Y.mean(0), ds.Y.std(0))))
    loop = ClosedLoop(model, ds, batch_size=2)
    starts = loop.starts(3)
    assert starts[0] == 1 and ds.frame[starts].min() >= 51 and starts[-1] + 3 < len(ds.X)
    rows = np.array([starts[0], starts[40]])[:, None] + np.arange(4)
    y = (torch.from_numpy(ds.Y) - model.y_mean) / model.y_std
    with torch.no_grad():
        loss = loop.loss(model, rows, y, joint_feedback(model))
    expected = explicit_loop_loss(model, ds, traj, rows, [clip_future] * len(rows))
    assert float(loss) == pytest.approx(expected, rel=1e-4)
    with pytest.raises(ValueError, match="rows"):
        loop.loss(model, rows[:, :1], y, joint_feedback(model))
    with pytest.raises(ValueError, match="generators"):
        finetune_rollout(model, ds.X, ds.Y, starts, steps=3, updates=1, batch_size=4, closed_loop=loop)


def test_closed_loop_finetuning_runs_and_lowers_its_loss(one_clip_dataset):
    from adherent_lite.mann.closed_loop import ClosedLoop

    ds, _ = one_clip_dataset
    model = tiny_model()
    model.set_normalization(*(a.astype(np.float64) for a in (ds.X.mean(0), ds.X.std(0), ds.Y.mean(0), ds.Y.std(0))))
    loop = ClosedLoop(model, ds, batch_size=4)
    starts = loop.starts(5)
    tuned = finetune_rollout(model, ds.X, ds.Y, starts, steps=5, updates=30, batch_size=4, lr=1e-3,
                             val_starts=starts[::20], log_every=10, progress=False, closed_loop=loop)
    h = tuned.rollout_history
    assert h.val_loss[-1] < h.val_loss[0] and tuned.metadata["rollout_stages"][-1]["closed_loop"]


def test_transitions_are_the_starts_and_stops_of_the_recording(one_clip_dataset):
    """Against the clip's own base speeds (central differences of its ground positions), now and
    60 frames ahead."""
    from adherent_lite.mann.closed_loop import ClosedLoop

    ds, traj = one_clip_dataset
    loop = ClosedLoop(tiny_model(), ds, batch_size=1)
    starts = loop.starts(5)
    speed = np.hypot(*np.gradient(traj.base_positions[:, :2], axis=0).T) * 60
    now, ahead = speed[ds.frame[starts]], speed[ds.frame[starts] + 60]
    expected = starts[(np.minimum(now, ahead) < 0.05) & (np.maximum(now, ahead) > 0.15)]
    found = loop.transitions(starts)
    assert len(expected) > 0 and np.array_equal(found, expected)


def test_sideways_starts_are_the_recording_s_side_steps(tmp_path, one_clip_dataset):
    """Against the clip's own base velocity (central differences of its ground positions) in the
    facing frame (iCub's base −x), on the rows clear of the thresholds; none in a forward walk."""
    from adherent_lite.mann.closed_loop import ClosedLoop
    from adherent_lite.mann.dataset import ClipInfo, MannDataset
    from adherent_lite.mann.features import build_features, feature_frames
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    traj = retarget(generate_clip("side", 8.0, seed=2).motion, icub(), progress=False)
    traj.save(tmp_path / "clip.npz")
    X, Y = build_features(traj)
    frames = feature_frames(traj.n_frames)
    n = len(frames)
    ds = MannDataset(X.astype(np.float32), Y.astype(np.float32), np.zeros(n, int), frames, np.zeros(n, int),
                     np.zeros(n, bool), (ClipInfo("clip", "synthetic", "side", False, traj.n_frames, 0),),
                     {"trajectory_dir": str(tmp_path)})
    loop = ClosedLoop(tiny_model(), ds, batch_size=1)
    starts = loop.starts(5)
    v = np.gradient(traj.base_positions[:, :2], axis=0) * 60
    facing = -traj.base_poses[:, :2, 0] / np.linalg.norm(traj.base_poses[:, :2, 0], axis=1, keepdims=True)
    along = np.sum(v * facing, axis=1)
    across = v[:, 1] * facing[:, 0] - v[:, 0] * facing[:, 1]
    f = ds.frame[starts]
    speed, lateral = np.hypot(along[f], across[f]), np.abs(across[f]) - np.abs(along[f])
    expected = (speed > 0.1) & (lateral > 0)
    clear = (np.abs(speed - 0.1) > 0.02) & (np.abs(lateral) > 0.02)
    found = np.isin(starts, loop.sideways(starts))
    assert expected[clear].sum() > 20 and np.array_equal(found[clear], expected[clear])
    forward = ClosedLoop(tiny_model(), one_clip_dataset[0], batch_size=1)
    assert len(forward.sideways(forward.starts(5))) == 0


def test_joystick_driven_sequences_step_the_generator_with_the_stick_that_asks_for_the_clip(one_clip_dataset):
    """With joystick=0.5 the first half of the batch is driven by the stick reading of each row
    (the joystick's path ending where the clip's future ends), the second half by the future itself;
    the loss equals explicit generators stepped with those readings."""
    from adherent_lite.mann.joystick import desired_trajectory, stick_readings
    from adherent_lite.mann.closed_loop import ClosedLoop

    ds, traj = one_clip_dataset
    model = tiny_model()
    model.set_normalization(*(a.astype(np.float64) for a in (ds.X.mean(0), ds.X.std(0), ds.Y.mean(0), ds.Y.std(0))))
    loop = ClosedLoop(model, ds, batch_size=2, joystick=0.5)
    starts = loop.starts(3)
    rows = np.array([starts[60], starts[60]])[:, None] + np.arange(4)
    m, f = loop.stick(rows[0])
    ends = [LAYOUT.points(ds.X[r, LAYOUT.x[b]].astype(float))[-1] for r in rows[0] for b in ("P", "D")]
    m_expected, f_expected = stick_readings(np.array(ends[0::2]), np.array(ends[1::2]), axes=loop.generators[0].joystick_axes)
    np.testing.assert_allclose(m, m_expected)
    np.testing.assert_allclose(f, f_expected)
    assert np.all(np.hypot(*m.T) > 0.1)  # mid-walk: a real stick reading, not a stop
    y = (torch.from_numpy(ds.Y) - model.y_mean) / model.y_std
    with torch.no_grad():
        loss = loop.loss(model, rows, y, joint_feedback(model))
    def stick(gen, x, r):
        (mt,), (ft,) = loop.stick(np.array([r]))
        return desired_trajectory(mt, ft, axes=gen.joystick_axes)

    expected = explicit_loop_loss(model, ds, traj, rows, [stick, clip_future])
    assert float(loss) == pytest.approx(expected, rel=1e-4)
    clip_only = ClosedLoop(model, ds, batch_size=2)
    with torch.no_grad():
        assert float(clip_only.loss(model, rows, y, joint_feedback(model))) != pytest.approx(float(loss), rel=1e-6)
    with pytest.raises(ValueError, match="joystick"):
        ClosedLoop(model, ds, batch_size=2, joystick=1.5)


def test_foot_error_is_the_soles_displacement_to_first_order(one_clip_dataset):
    """J (ŝ − s) against the forward-kinematics difference of the soles (pinocchio) for a small joint
    change; the loss term adds foot_weight times it."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.mann.closed_loop import ClosedLoop
    from adherent_lite.robots import icub

    ds, _ = one_clip_dataset
    model = tiny_model()
    model.set_normalization(*(a.astype(np.float64) for a in (ds.X.mean(0), ds.X.std(0), ds.Y.mean(0), ds.Y.std(0))))
    loop = ClosedLoop(model, ds, batch_size=2, foot_weight=2.0)
    rows = np.array([30, 90])
    s = ds.Y[rows][:, LAYOUT.y["s"]].astype(np.float64)
    delta = np.random.default_rng(0).normal(scale=1e-3, size=s.shape)
    y_hat = ds.Y[rows].astype(np.float64).copy()
    y_hat[:, LAYOUT.y["s"]] = s + delta
    pred = (torch.from_numpy(y_hat.astype(np.float32)) - model.y_mean) / model.y_std
    kin = Kinematics.from_robot(icub())
    sole = lambda q: np.concatenate([kin.update(np.eye(4), q).frame_pose(f)[:3, 3] for f in ("l_sole", "r_sole")])
    fd = np.array([sole(a + d) - sole(a) for a, d in zip(s, delta)]) * 100.0  # cm
    assert float(loop.foot_error(model, pred, rows)) == pytest.approx(np.mean(fd ** 2), rel=2e-2)
    y = (torch.from_numpy(ds.Y) - model.y_mean) / model.y_std
    seq = np.array([loop.starts(2)[10]])[:, None] + np.arange(3)
    plain = ClosedLoop(model, ds, batch_size=1)
    with torch.no_grad():
        with_feet = ClosedLoop(model, ds, batch_size=1, foot_weight=2.0).loss(model, seq, y, joint_feedback(model))
        assert float(with_feet) > float(plain.loss(model, seq, y, joint_feedback(model)))
    with pytest.raises(ValueError, match="foot_weight"):
        ClosedLoop(model, ds, batch_size=1, foot_weight=-1.0)


def test_drift_term_is_the_support_sole_s_extra_motion_summed_over_the_rollout(one_clip_dataset):
    """drift_weight · mean(E²), E = Σ_t J_f(s_t) [(ŝ_t − ŝ_{t−1}) − (s_t − s_{t−1})] [cm] with f the
    generator's support foot before each step: against generators stepped by hand and the sole's
    Jacobian by central differences of its forward kinematics (pinocchio)."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.mann.closed_loop import ClosedLoop
    from adherent_lite.mann.generator import TrajectoryGenerator
    from adherent_lite.robots import icub

    ds, traj = one_clip_dataset
    model = tiny_model()
    model.set_normalization(*(a.astype(np.float64) for a in (ds.X.mean(0), ds.X.std(0), ds.Y.mean(0), ds.Y.std(0))))
    starts = ClosedLoop(model, ds, batch_size=2).starts(3)
    rows = np.array([starts[5], starts[70]])[:, None] + np.arange(4)
    s_cols = LAYOUT.y["s"]
    assert np.allclose(ds.Y[rows[:, 0]][:, s_cols], traj.joint_positions[ds.frame[rows[:, 0]]], atol=1e-6)  # restart
    y = (torch.from_numpy(ds.Y) - model.y_mean) / model.y_std
    w = 0.5
    with torch.no_grad():
        plain = ClosedLoop(model, ds, batch_size=2).loss(model, rows, y, joint_feedback(model))
        drifted = ClosedLoop(model, ds, batch_size=2, drift_weight=w).loss(model, rows, y, joint_feedback(model))
    kin = Kinematics.from_robot(icub())
    sole = lambda q, f: kin.update(np.eye(4), q).frame_pose(f"{f[0]}_sole")[:3, 3]
    E = np.zeros((len(rows), 3))
    for i, seq in enumerate(rows):
        gen = TrajectoryGenerator.from_recording(model, traj, int(ds.frame[seq[0]]))
        s_hat_prev, pred = ds.Y[seq[0]][s_cols].astype(np.float64), None
        for t in range(1, 4):
            foot = gen.states[-1].support_foot
            xt = gen.prepare(desired=clip_future(gen, ds.X[seq[t - 1]].astype(float), seq[t - 1]))
            if pred is not None:
                xt[LAYOUT.x["s_prev"]], xt[LAYOUT.x["s_dot_prev"]] = pred[LAYOUT.y["s"]], pred[LAYOUT.y["s_dot"]]
            pred = model.predict(xt)
            d = (pred[s_cols] - s_hat_prev) - (ds.Y[seq[t]][s_cols] - ds.Y[seq[t - 1]][s_cols]).astype(np.float64)
            q, n = ds.Y[seq[t]][s_cols].astype(np.float64), np.linalg.norm(d)
            h = 1e-6
            E[i] += (sole(q + h * d / n, foot) - sole(q - h * d / n, foot)) / (2 * h) * n * 100.0
            s_hat_prev = pred[s_cols]
            gen.advance(pred)
    assert float(drifted - plain) > 1e-3 and float(drifted - plain) == pytest.approx(w * np.mean(E ** 2), rel=1e-3)
    with pytest.raises(ValueError, match="drift_weight"):
        ClosedLoop(model, ds, batch_size=1, drift_weight=float("nan"))
