"""MANN model (thesis §5.1.2, Eq. 5.1.7): blending vs an explicit per-sample loop, K = 1 vs a plain
MLP, gradients vs autograd of the explicit formula, persistence, bad input."""

import numpy as np
import pytest
import torch
from torch import nn

from adherent_lite.mann.model import MANN, BlendedLinear, load_mann


def small(K=3, **kw):
    torch.manual_seed(0)
    return MANN(input_size=7, output_size=5, n_experts=K, hidden=(16, 12), gating_hidden=(6, 6), **kw).double().eval()


def explicit_forward(net, x):
    """Thesis Eqs. (5.1.2), (5.1.5), (5.1.7) sample by sample, with the blended W and b formed explicitly."""
    outs, thetas = [], []
    for xi in x:
        h = xi
        for i, lin in enumerate(net.gating):
            h = lin.weight @ h + lin.bias
            h = torch.nn.functional.elu(h) if i < len(net.gating) - 1 else h
        theta = torch.exp(h) / torch.exp(h).sum()
        h = xi
        for i, layer in enumerate(net.layers):
            W = sum(theta[k] * layer.weight[k] for k in range(net.n_experts))
            b = sum(theta[k] * layer.bias[k] for k in range(net.n_experts))
            h = W @ h + b
            h = torch.nn.functional.elu(h) if i < len(net.layers) - 1 else h
        outs.append(h)
        thetas.append(theta)
    return torch.stack(outs), torch.stack(thetas)


def test_batched_blending_equals_per_sample_loop():
    net = small()
    x = torch.randn(9, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    y_ref, theta_ref = explicit_forward(net, x)
    with torch.no_grad():
        assert torch.allclose(net(x), y_ref, atol=1e-6, rtol=0)
        assert torch.allclose(net.gate(x), theta_ref, atol=1e-6, rtol=0)
    assert torch.allclose(theta_ref.sum(1), torch.ones(9, dtype=torch.float64))


def test_blended_layer_never_forms_per_sample_weights():
    layer = BlendedLinear(4, 3, 2).double()
    x = torch.randn(5, 4, dtype=torch.float64)
    theta = torch.softmax(torch.randn(5, 2, dtype=torch.float64), 1)
    W = torch.einsum("nk,koi->noi", theta, layer.weight)  # the oracle materializes them
    ref = torch.einsum("noi,ni->no", W, x) + theta @ layer.bias
    assert torch.allclose(layer(x, theta), ref, atol=1e-12)


def test_single_expert_is_a_plain_mlp():
    net = small(K=1)
    mlp = nn.Sequential(nn.Linear(7, 16), nn.ELU(), nn.Linear(16, 12), nn.ELU(), nn.Linear(12, 5)).double()
    with torch.no_grad():
        for lin, layer in zip(mlp[::2], net.layers):
            lin.weight.copy_(layer.weight[0])
            lin.bias.copy_(layer.bias[0])
    x = torch.randn(6, 7, dtype=torch.float64)
    with torch.no_grad():
        assert torch.allclose(net(x), mlp(x), atol=1e-12)
        assert torch.equal(net.gate(x), torch.ones(6, 1, dtype=torch.float64))


def test_gradients_match_autograd_of_the_explicit_formula():
    net = small()
    x = torch.randn(4, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    target = torch.randn(4, 5, dtype=torch.float64)
    params = list(net.parameters())
    g_model = torch.autograd.grad(((net(x) - target) ** 2).mean(), params)
    g_ref = torch.autograd.grad(((explicit_forward(net, x)[0] - target) ** 2).mean(), params)
    for a, b in zip(g_model, g_ref):
        assert torch.allclose(a, b, atol=1e-10)


def test_dropout_keep_probability_on_inputs_and_hidden_layers():
    net = small().train()
    assert net.dropout.p == pytest.approx(0.3)
    x = torch.ones(20000, 7, dtype=torch.float64)
    kept = (net.dropout(x) != 0).double().mean()
    assert abs(float(kept) - 0.7) < 0.02
    torch.manual_seed(0)
    a = net(x[:3])
    assert not torch.allclose(a, net(x[:3]))  # train mode is stochastic, eval mode is not
    net.eval()
    assert torch.equal(net(x[:3]), net(x[:3]))


def test_predict_applies_the_stored_statistics():
    net = small()
    rng = np.random.default_rng(0)
    xm, xs, ym, ys = rng.normal(size=7), rng.uniform(0.5, 2, 7), rng.normal(size=5), rng.uniform(0.5, 2, 5)
    xs[2] = 0.0  # a constant input: divided by 1, not 0
    ys[1] = 0.0  # a constant output: predicted as its mean
    net.set_normalization(xm, xs, ym, ys)
    X = rng.normal(size=(4, 7))
    xs_used = np.where(xs == 0, 1, xs)
    with torch.no_grad():
        z = net(torch.tensor((X - xm) / xs_used, dtype=torch.float64)).numpy()
    assert np.allclose(net.predict(X), z * ys + ym, atol=1e-5)
    assert np.allclose(net.predict(X)[:, 1], ym[1], atol=1e-5)
    y, theta = net.predict(X[0], return_blending=True)
    assert y.shape == (5,) and theta.shape == (3,)
    net.train()
    net.predict(X)
    assert net.training  # mode restored


def test_thesis_sizes():
    net = MANN()
    assert (net.input_size, net.output_size, net.n_experts) == (137, 101, 4)
    assert [tuple(l.weight.shape) for l in net.layers] == [(4, 512, 137), (4, 512, 512), (4, 101, 512)]
    assert [tuple(l.weight.shape) for l in net.gating] == [(32, 137), (32, 32), (4, 32)]


def test_gating_subset():
    net = small(gating_indices=(0, 3))
    assert net.gating[0].weight.shape == (6, 2)
    x = torch.randn(3, 7, dtype=torch.float64)
    x2 = x.clone()
    x2[:, [1, 2, 4, 5, 6]] = 0
    with torch.no_grad():
        assert torch.equal(net.gate(x), net.gate(x2))
    with pytest.raises(ValueError, match="gating_indices"):
        small(gating_indices=(0, 7))


def test_save_load_roundtrip_and_architecture_mismatch(tmp_path):
    net = small().float()
    net.set_normalization(np.arange(7.0), np.ones(7), np.zeros(5), 2 * np.ones(5))
    path = net.save(tmp_path / "m.pt", metadata={"epochs": 3})
    loaded = load_mann(path)
    X = np.random.default_rng(0).normal(size=(3, 7))
    assert np.array_equal(loaded.predict(X), net.predict(X))
    assert loaded.metadata == {"epochs": 3} and loaded.n_experts == 3
    with pytest.raises(ValueError, match="n_experts: 3 vs 2"):
        small(K=2).float().load_weights(path)
    with pytest.raises(ValueError, match="hidden"):
        MANN(input_size=7, output_size=5, n_experts=3, hidden=(8, 12), gating_hidden=(6, 6)).load_weights(path)
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a MANN file"):
        load_mann(tmp_path / "other.pt")


def test_bad_input():
    net = small().float()
    with pytest.raises(ValueError, match=r"X must have shape \(N, 7\)"):
        net.predict(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="X must be finite"):
        net.predict(np.full((1, 7), np.nan))
    with pytest.raises(ValueError, match="X must have 2 dimension"):
        net.predict(np.zeros((1, 1, 7)))
    with pytest.raises(TypeError, match="X must be a real numeric array"):
        net.predict([["a"] * 7])
    with pytest.raises(ValueError, match=r"x must have shape \(N, 7\)"):
        net(torch.zeros(2, 8))
    with pytest.raises(ValueError, match="x_std must have shape"):
        net.set_normalization(np.zeros(7), np.ones(6), np.zeros(5), np.ones(5))
    with pytest.raises(ValueError, match="n_experts must be >= 1"):
        MANN(n_experts=0)
    with pytest.raises(ValueError, match="keep_prob"):
        MANN(keep_prob=0.0)


def test_residual_outputs_add_their_input_back():
    """With residual pairs the network models y - x on those columns: predict (and the sample
    predictor) add x back; without, the config is the thesis' (old files load unchanged)."""
    import torch

    from adherent_lite.mann.model import SamplePredictor
    from adherent_lite.mann.columns import joint_residual
    from adherent_lite.mann.train import train_mann

    torch.manual_seed(0)
    plain = MANN(input_size=6, output_size=4, n_experts=2, hidden=(8,), gating_hidden=(4,))
    assert "residual" not in plain.config
    net = MANN(input_size=6, output_size=4, n_experts=2, hidden=(8,), gating_hidden=(4,), residual=[[1, 3], [2, 0]])
    net.load_state_dict(plain.state_dict())
    X = np.random.default_rng(0).normal(size=(5, 6))
    y0, y1 = plain.predict(X), net.predict(X)
    assert np.allclose(y1[:, [0, 3]], y0[:, [0, 3]]) and np.allclose(y1[:, 1], y0[:, 1] + X[:, 3])
    assert np.allclose(y1[:, 2], y0[:, 2] + X[:, 0])
    assert np.allclose(SamplePredictor(net)(X[0])[0], y1[0], atol=1e-5)
    assert np.allclose(net.residual_target(X, y1), y0)
    for bad in ([[4, 0]], [[0, 6]], [[1, 0], [1, 2]]):
        with pytest.raises(ValueError, match="residual must be distinct"):
            MANN(input_size=6, output_size=4, residual=bad)
    # trained on y = x0 + 0.001 x1 with y the residual of x0: the network only has to learn the small part
    rng = np.random.default_rng(1)
    Xt = rng.normal(size=(400, 2))
    Yt = Xt[:, :1] + 0.001 * Xt[:, 1:]
    res = train_mann(Xt, Yt, epochs=3, n_experts=1, hidden=(8,), gating_hidden=(2,), residual=[[0, 0]])
    assert res.y_std.numpy()[0] == pytest.approx(0.001, rel=0.1)  # the statistics are the residual's
    assert np.abs(res.predict(Xt) - Yt).max() < 0.01
    from adherent_lite.mann.features import LAYOUT

    cols = joint_residual(137)
    assert len(cols) == 32 and cols[0] == [LAYOUT.y["s"].start, LAYOUT.x["s_prev"].start]
    assert cols[-1] == [LAYOUT.y["s"].stop - 1, LAYOUT.x["s_prev"].stop - 1]
