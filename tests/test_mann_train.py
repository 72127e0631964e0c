"""MANN training (thesis §5.5): AdamW decay actually applied, warm-restart schedule, resume = uninterrupted."""

import numpy as np
import pytest
import torch

from adherent_lite.mann.model import MANN
from adherent_lite.mann.train import CHECKPOINT, make_optimizer, make_scheduler, normalization, train_mann

ARCH = dict(n_experts=2, hidden=(16, 16), gating_hidden=(4, 4))


def task(n=256, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5))
    Y = np.column_stack([np.sin(X[:, 0]) + X[:, 1] * X[:, 2], np.cos(X[:, 3]), 3 * X[:, 4] + 10])
    return X, Y


def test_weight_decay_is_applied_every_step():
    torch.manual_seed(0)
    net = MANN(input_size=5, output_size=3, **ARCH)
    opt = make_optimizer(net)
    assert all(g["weight_decay"] == 2.5e-3 and g["lr"] == 1e-4 for g in opt.param_groups)
    assert sum(len(g["params"]) for g in opt.param_groups) == len(list(net.parameters()))
    before = [p.detach().clone() for p in net.parameters()]
    for p in net.parameters():
        p.grad = torch.zeros_like(p)  # no gradient: Adam moves nothing, only the decay acts
    opt.step()
    for p, p0 in zip(net.parameters(), before):
        assert torch.allclose(p, p0 * (1 - 1e-4 * 2.5e-3), rtol=0, atol=1e-12)
        assert not torch.equal(p, p0)


def test_warm_restart_schedule():
    net = torch.nn.Linear(1, 1)
    opt = make_optimizer(net)
    sched = make_scheduler(opt)
    lrs = []
    for epoch in range(72):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step(epoch + 1)
    lrs = np.array(lrs)
    assert lrs[0] == pytest.approx(1e-4)
    assert lrs[5] == pytest.approx(0.5e-4)  # half-way through the first cycle of 10
    for restart in (10, 30, 70):  # T_i = 10, T_mul = 2
        assert lrs[restart] == pytest.approx(1e-4) and lrs[restart - 1] < 0.05e-4
    assert lrs[20] == pytest.approx(0.5e-4)


def test_loss_decreases_and_statistics_come_from_the_training_arrays():
    X, Y = task(600)
    net = train_mann(X[:500], Y[:500], X[500:], Y[500:], epochs=6, lr=1e-2, **ARCH)
    h = net.history
    assert h.epochs == 6 and len(h.train_loss) == len(h.val_loss) == len(h.lr) == 6
    assert h.train_loss[-1] < 0.8 * h.train_loss[0]  # dropout 0.3 on 5 inputs keeps the train loss high
    assert h.val_loss[-1] < 0.85 * h.val_loss[0]
    xm, xs, ym, ys = normalization(X[:500], Y[:500])
    assert np.allclose(net.x_mean.numpy(), xm, atol=1e-6) and np.allclose(net.y_std.numpy(), ys, atol=1e-5)
    assert not net.training
    assert net.metadata["epochs"] == 6 and net.metadata["weight_decay"] == 2.5e-3


def test_resume_gives_the_same_result_as_an_uninterrupted_run(tmp_path):
    X, Y = task(100)
    full = train_mann(X, Y, epochs=3, seed=3, out_dir=tmp_path / "a", **ARCH)
    train_mann(X, Y, epochs=1, seed=3, out_dir=tmp_path / "b", **ARCH)
    assert (tmp_path / "b" / CHECKPOINT).exists() and not (tmp_path / "b" / (CHECKPOINT + ".tmp")).exists()
    resumed = train_mann(X, Y, epochs=3, seed=3, out_dir=tmp_path / "b", resume=True, **ARCH)
    for (k, a), (_, b) in zip(full.state_dict().items(), resumed.state_dict().items()):
        assert torch.equal(a, b), k
    assert resumed.history.train_loss == full.history.train_loss
    other = train_mann(X, Y, epochs=1, seed=4, **ARCH)
    assert not torch.equal(other.layers[0].weight, train_mann(X, Y, epochs=1, seed=3, **ARCH).layers[0].weight)
    from adherent_lite.mann.train import model_from_checkpoint

    exported = model_from_checkpoint(tmp_path / "a" / CHECKPOINT)
    assert torch.equal(exported.layers[1].weight, full.layers[1].weight) and exported.metadata["epochs"] == 3
    ckpt = torch.load(tmp_path / "a" / CHECKPOINT, weights_only=False)
    assert ckpt["optimizer"]["param_groups"][0]["weight_decay"] == 2.5e-3


def test_bad_input(tmp_path):
    X, Y = task(20)
    with pytest.raises(ValueError, match="X_train and Y_train must have the same number"):
        train_mann(X, Y[:10], epochs=1, **ARCH)
    with pytest.raises(ValueError, match="X_train must be finite"):
        train_mann(np.full_like(X, np.nan), Y, epochs=1, **ARCH)
    with pytest.raises(ValueError, match=r"X_val must have shape \(N, 5\)"):
        train_mann(X, Y, X[:, :4], Y, epochs=1, **ARCH)
    with pytest.raises(FileNotFoundError, match="resume=True needs a checkpoint"):
        train_mann(X, Y, epochs=1, out_dir=tmp_path, resume=True, **ARCH)
    train_mann(X, Y, epochs=1, out_dir=tmp_path, **ARCH)
    with pytest.raises(ValueError, match="another architecture or training data"):
        train_mann(X, Y, epochs=2, out_dir=tmp_path, resume=True, n_experts=3, hidden=(16, 16), gating_hidden=(4, 4))
    with pytest.raises(ValueError, match="epochs must be >= 1"):
        train_mann(X, Y, epochs=0, **ARCH)


def test_cli_trains_resumes_and_exports(tmp_path, capsys):
    from adherent_lite.cli import main
    from adherent_lite.mann.model import load_mann

    X, Y = np.zeros((40, 137)), np.zeros((40, 101))
    X[:, 0] = np.linspace(-1, 1, 40)
    np.savez(tmp_path / "d.npz", X_train=X, Y_train=Y, X_test=X[:8], Y_test=Y[:8])
    args = ["train-mann", "--data", str(tmp_path / "d.npz"), "--out", str(tmp_path / "run"), "--quiet",
            "--experts", "2", "--stride", "2"]
    assert main(args + ["--epochs", "1"]) == 0
    assert main(args + ["--epochs", "2", "--resume"]) == 0
    assert "trained 2 epochs" in capsys.readouterr().out
    model = load_mann(tmp_path / "run" / "mann.pt")
    assert model.n_experts == 2 and model.metadata["epochs"] == 2 and model.metadata["n_train"] == 20
    assert "train-mann" in model.metadata["command"]
    assert len(model.metadata["initial_joints"]) == 32 and model.metadata["history"]["epochs"] == 2
    test = np.zeros(40, bool)
    test[30:] = True
    np.savez(tmp_path / "ds.npz", X=X, Y=Y, test=test)  # the MannDataset layout
    assert main(["train-mann", "--data", str(tmp_path / "ds.npz"), "--out", str(tmp_path / "run2"), "--quiet",
                 "--epochs", "1"]) == 0
    assert load_mann(tmp_path / "run2" / "mann.pt").metadata["n_train"] == 30


def test_standing_posture_picks_the_still_rows():
    from adherent_lite.mann.features import LAYOUT
    from adherent_lite.mann.train import standing_posture

    X = np.zeros((6, 137))
    X[:, LAYOUT.x["s_prev"]] = np.arange(6)[:, None]
    V = LAYOUT.points(X[:, LAYOUT.x["V"]])
    V[:3, 5] = [0.5, 0.0]  # rows 0-2 walk
    X[:, LAYOUT.x["V"]] = LAYOUT.flatten(V)
    assert np.allclose(standing_posture(X), 4.0)


def test_cli_default_data_is_the_chapter_dataset(tmp_path, monkeypatch):
    import adherent_lite.mann.dataset as dataset
    from adherent_lite.cli import main
    from adherent_lite.mann.model import load_mann

    calls = []

    class Fake:
        def split(self, name):
            n = 30 if name == "train" else 6
            return np.random.default_rng(0).normal(size=(n, 137)), np.zeros((n, 101))

    monkeypatch.setattr(dataset, "build_dataset", lambda **kw: calls.append(kw) or Fake())
    assert main(["train-mann", "--out", str(tmp_path), "--epochs", "1", "--quiet", "--scale", "0.1"]) == 0
    assert calls == [{"seed": 0, "scale": 0.1, "crouching": False, "progress": False}]
    assert load_mann(tmp_path / "mann.pt").metadata["data"] == "build_dataset(seed=0, scale=0.1)"


def test_cli_crouching_builds_the_crouching_dataset(tmp_path, monkeypatch):
    import adherent_lite.mann.dataset as dataset
    from adherent_lite.cli import main
    from adherent_lite.mann.features import HEAD_LAYOUT
    from adherent_lite.mann.model import load_mann

    calls = []

    class Fake:
        def split(self, name):
            n = 30 if name == "train" else 6
            X = np.random.default_rng(0).normal(size=(n, HEAD_LAYOUT.input_size))
            X[:, HEAD_LAYOUT.x["s_prev"]] = 0.25  # the joints, where standing_posture must read them
            X[:, HEAD_LAYOUT.x["V"]] = 0.0
            X[:, HEAD_LAYOUT.x["s_dot_prev"]] = 0.0
            return X, np.zeros((n, HEAD_LAYOUT.output_size))

    monkeypatch.setattr(dataset, "build_dataset", lambda **kw: calls.append(kw) or Fake())
    assert main(["train-mann", "--out", str(tmp_path), "--epochs", "1", "--quiet", "--crouching"]) == 0
    assert calls == [{"seed": 0, "scale": 1.0, "crouching": True, "progress": False}]
    model = load_mann(tmp_path / "mann.pt")
    assert (model.input_size, model.output_size) == (161, 113)
    assert model.metadata["data"] == "build_dataset(seed=0, scale=1, crouching=True)"
    assert np.allclose(model.metadata["initial_joints"], 0.25)


def test_input_noise_denoises_only_the_chosen_columns(tmp_path):
    """y = (x0, x1) with unit-variance inputs: noise of std 1 (z-scored) on x0 alone makes the best
    prediction of y0 from a noisy x0 the regression-diluted E[x0 | x0 + n] = (x0 + n) / 2, so the
    slope the network learns for y0 halves while y1's stays 1; without noise both stay 1. The noise
    is in the checkpoint and the metadata: a resume with other noise is refused."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3000, 2))
    arch = dict(n_experts=1, hidden=(16, 16), gating_hidden=(4,), keep_prob=1.0)

    def slopes(net):
        g = np.linspace(-1, 1, 21)
        grid = np.column_stack([g, g])
        y = net.predict(grid)
        return np.polyfit(g, y[:, 0], 1)[0], np.polyfit(g, y[:, 1], 1)[0]

    clean = train_mann(X, X, epochs=8, lr=3e-3, seed=0, **arch)
    noisy = train_mann(X, X, epochs=8, lr=3e-3, seed=0, input_noise=1.0, noise_columns=[0],
                       out_dir=tmp_path, **arch)
    s0, s1 = slopes(clean)
    n0, n1 = slopes(noisy)
    assert s0 == pytest.approx(1.0, abs=0.1) and s1 == pytest.approx(1.0, abs=0.1)
    assert n0 == pytest.approx(0.5, abs=0.1) and n1 == pytest.approx(1.0, abs=0.1)
    assert noisy.metadata["input_noise"] == 1.0 and noisy.metadata["noise_columns"] == [0]
    with pytest.raises(ValueError, match="another architecture or training data"):
        train_mann(X, X, epochs=9, seed=0, input_noise=0.5, noise_columns=[0], out_dir=tmp_path, resume=True, **arch)
    with pytest.raises(ValueError, match="noise_columns must be column indices"):
        train_mann(X, X, epochs=1, input_noise=1.0, noise_columns=[2], **arch)
    with pytest.raises(ValueError, match="input_noise must be"):
        train_mann(X, X, epochs=1, input_noise=-1.0, **arch)


def test_joint_state_columns():
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT
    from adherent_lite.mann.columns import joint_state_columns

    for layout in (LAYOUT, HEAD_LAYOUT):
        cols = joint_state_columns(layout.input_size)
        assert len(cols) == 64 and cols[0] == layout.x["s_prev"].start and cols[-1] == layout.x["s_dot_prev"].stop - 1
    with pytest.raises(ValueError, match="input_size must be 137 or 161"):
        joint_state_columns(100)
    from adherent_lite.mann.columns import noise_columns

    assert noise_columns("all", 137) is None
    assert np.array_equal(noise_columns("joints", 137), joint_state_columns(137))
    assert np.array_equal(noise_columns("velocities", 161), np.arange(161)[HEAD_LAYOUT.x["s_dot_prev"]])


def test_shared_joint_scales():
    """normalization with groups: each group's std is its mean std, other columns keep their own; the
    CLI groups are the joint blocks of the input and the output; train_mann stores them and uses them."""
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT
    from adherent_lite.mann.columns import joint_std_groups

    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 4)) * [1.0, 2.0, 4.0, 8.0]
    Y = rng.normal(size=(500, 2)) * [1.0, 3.0]
    _, xs, _, ys = normalization(X, Y, x_groups=[[1, 2]], y_groups=[[0, 1]])
    own = X.std(0)
    assert np.allclose(xs, [own[0], (own[1] + own[2]) / 2, (own[1] + own[2]) / 2, own[3]])
    assert np.allclose(ys, Y.std(0).mean())
    net = train_mann(X, Y, epochs=1, x_std_groups=[[1, 2]], y_std_groups=[[0, 1]], **ARCH)
    assert np.allclose(net.x_std.numpy(), xs, rtol=1e-6) and net.metadata["x_std_groups"] == [[1, 2]]
    with pytest.raises(ValueError, match="x_std_groups must be non-empty arrays of column indices"):
        train_mann(X, Y, epochs=1, x_std_groups=[[4]], **ARCH)
    for layout in (LAYOUT, HEAD_LAYOUT):
        g = joint_std_groups(layout.input_size)
        assert [len(c) for c in g["x_std_groups"] + g["y_std_groups"]] == [32] * 4
        assert g["y_std_groups"][0][0] == layout.y["s"].start and g["x_std_groups"][1][-1] == layout.x["s_dot_prev"].stop - 1


def test_noise_on_a_residual_input_moves_its_target():
    """y = x0 + 0.3 x1 as a residual of x0 (the change is 0.3 x1): with noise n on x0 the target of
    the change is 0.3 x1 - n, so the network learns to undo a perturbation: the best prediction is
    0.3 x1 + E[x0 | x0 + n] = 0.3 x1 + (x0 + n) / 2 (unit variances), slope 1/2 in the noisy input,
    where without noise it is 1."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3000, 2))
    Y = X[:, :1] + 0.3 * X[:, 1:]
    arch = dict(n_experts=1, hidden=(16, 16), gating_hidden=(4,), keep_prob=1.0, residual=[[0, 0]])
    plain = train_mann(X, Y, epochs=6, lr=3e-3, seed=0, **arch)
    noisy = train_mann(X, Y, epochs=6, lr=3e-3, seed=0, input_noise=1.0, noise_columns=[0], **arch)
    g = np.column_stack([np.linspace(-1, 1, 21), np.zeros(21)])
    assert np.polyfit(g[:, 0], plain.predict(g)[:, 0], 1)[0] == pytest.approx(1.0, abs=0.05)
    assert np.polyfit(g[:, 0], noisy.predict(g)[:, 0], 1)[0] == pytest.approx(0.5, abs=0.1)
