"""Tests of adherent_lite.nn_scratch against torch autograd (float64), finite differences and scipy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from scipy.stats import multivariate_normal

from adherent_lite import nn_scratch as nn



@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    """Tiny matrices: extra torch threads only add synchronization overhead (restored afterwards)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TORCH_ACT = {
    "sigmoid": lambda z, alpha: torch.sigmoid(z),
    "tanh": lambda z, alpha: torch.tanh(z),
    "relu": lambda z, alpha: F.relu(z),
    "elu": lambda z, alpha: F.elu(z, alpha=alpha),
    "linear": lambda z, alpha: z,
}


def torch_loss_and_grads(params, activation, X, Y, weight_decay=0.0, alpha=1.0):
    """The oracle: the same network written with torch ops, differentiated by autograd."""
    leaves = [(torch.tensor(W, requires_grad=True), torch.tensor(b, requires_grad=True)) for W, b in params]
    a = torch.tensor(X)
    assert a.dtype == leaves[0][0].dtype == torch.float64
    for l, (W, b) in enumerate(leaves):
        a = F.linear(a, W, b)  # torch.nn.Linear layout: weight (out, in), as Eq. 2.1.8
        if l < len(leaves) - 1:
            a = TORCH_ACT[activation](a, alpha)
    loss = ((a - torch.tensor(Y)) ** 2).sum(dim=1).mean()
    loss = loss + weight_decay * sum((W**2).sum() for W, _ in leaves)
    loss.backward()
    return loss.item(), [(W.grad.numpy(), b.grad.numpy()) for W, b in leaves]


def random_problem(n_hidden_layers, seed, n=17):
    rng = np.random.default_rng(seed)
    sizes = [int(rng.integers(1, 7))] + [int(rng.integers(2, 9)) for _ in range(n_hidden_layers)]
    sizes.append(int(rng.integers(1, 5)))
    X = rng.normal(size=(n, sizes[0]))
    Y = rng.normal(size=(n, sizes[-1]))
    return sizes, X, Y


def random_mlp(sizes, activation, seed, alpha=1.0):
    """An MLP with non-zero biases: zero biases make exact ReLU kinks (z = 0) likely in narrow nets."""
    mlp = nn.MLP(sizes, activation=activation, seed=seed, alpha=alpha)
    rng = np.random.default_rng(seed + 1000)
    for _, b in mlp.params:
        b += rng.normal(size=b.shape) * 0.3
    return mlp


# --- activations -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", nn.ACTIVATIONS)
def test_activation_and_derivative_match_torch(name):
    z = np.concatenate([np.linspace(-40, 40, 81), np.linspace(-2, 2, 41), [0.0, 1e-12, -1e-12]])
    alpha = 1.7
    zt = torch.tensor(z, requires_grad=True)
    at = TORCH_ACT[name](zt, alpha)
    at.sum().backward()
    np.testing.assert_allclose(nn.activation(name, z, alpha), at.detach().numpy(), rtol=1e-13, atol=0)
    # absolute 1e-15 on h' <= alpha: 1 - tanh^2 loses relative accuracy where it is ~1e-16 anyway
    np.testing.assert_allclose(nn.activation_derivative(name, z, alpha), zt.grad.numpy(), rtol=1e-12, atol=1e-15)


def test_named_activations_follow_the_thesis_definitions():
    z = np.linspace(-3, 3, 13)
    np.testing.assert_allclose(nn.sigmoid(z), 1 / (1 + np.exp(-z)), rtol=1e-14)  # Eq. 2.1.2
    np.testing.assert_allclose(nn.tanh(z), (np.exp(2 * z) - 1) / (np.exp(2 * z) + 1), rtol=1e-12)  # 2.1.3
    np.testing.assert_array_equal(nn.relu(z), np.where(z > 0, z, 0))  # Eq. 2.1.4
    np.testing.assert_array_equal(nn.linear(z), z)  # Eq. 2.1.5
    np.testing.assert_allclose(nn.elu(z, 0.5), np.where(z > 0, z, 0.5 * (np.exp(z) - 1)), rtol=1e-14)  # 2.1.6
    assert np.all(np.isfinite(nn.sigmoid(np.array([-800.0, 800.0]))))


def test_softmax_and_its_backward_match_torch():
    rng = np.random.default_rng(3)
    z = rng.normal(size=(5, 4)) * 30  # large logits: the max shift must keep it finite
    g = rng.normal(size=(5, 4))
    zt = torch.tensor(z, requires_grad=True)
    st = torch.softmax(zt, dim=-1)
    (st * torch.tensor(g)).sum().backward()
    s = nn.softmax(z)
    np.testing.assert_allclose(s, st.detach().numpy(), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(nn.softmax_backward(s, g), zt.grad.numpy(), rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(nn.softmax(z, axis=0).sum(axis=0), 1.0)


# --- gradients ---------------------------------------------------------------------------------


@pytest.mark.parametrize("weight_decay", [0.0, 0.03])
@pytest.mark.parametrize("activation", nn.ACTIVATIONS)
@pytest.mark.parametrize("n_hidden_layers", [0, 1, 2, 3, 4])  # depth (layers with weights) 1 to 5
def test_gradients_match_torch_autograd(n_hidden_layers, activation, weight_decay):
    sizes, X, Y = random_problem(n_hidden_layers, seed=100 * n_hidden_layers + len(activation))
    mlp = random_mlp(sizes, activation, seed=n_hidden_layers, alpha=0.8)
    loss, grads = nn.mse_loss_and_grads(mlp, X, Y, weight_decay=weight_decay)
    loss_t, grads_t = torch_loss_and_grads(mlp.params, activation, X, Y, weight_decay, alpha=0.8)
    assert loss == pytest.approx(loss_t, rel=1e-12)
    assert len(grads) == len(mlp.params) == len(sizes) - 1
    for (gW, gb), (tW, tb), (W, b) in zip(grads, grads_t, mlp.params):
        assert gW.shape == W.shape and gb.shape == b.shape
        for g, t in ((gW, tW), (gb, tb)):
            np.testing.assert_allclose(g, t, rtol=1e-8, atol=1e-8 * max(np.abs(t).max(), 1e-300))
    np.testing.assert_allclose(mlp.forward(X), mlp.forward_cache(X).a[-1])


@pytest.mark.parametrize("weight_decay", [0.0, 0.05])
@pytest.mark.parametrize("activation", nn.ACTIVATIONS)
def test_finite_difference_check(activation, weight_decay):
    sizes, X, Y = random_problem(3, seed=len(activation))
    mlp = random_mlp(sizes, activation, seed=1)
    check = nn.gradient_check(mlp, X, Y, weight_decay=weight_decay)
    assert check.n_checked == mlp.n_params
    assert check.max_rel_error < 1e-6 and check.norm_rel_error < 1e-7, check


def test_relu_kink_convention_matches_torch():
    """Narrow ReLU layers with zero biases put some z exactly at 0; there we use h'(0) = 0 like torch."""
    X, Y = np.random.default_rng(0).normal(size=(32, 4)), np.random.default_rng(1).normal(size=(32, 3))
    mlp = nn.MLP([4, 2, 2, 3, 3], activation="relu", seed=4)
    assert sum(int(np.sum(z == 0.0)) for z in mlp.forward_cache(X).z) > 0
    _, grads = nn.mse_loss_and_grads(mlp, X, Y)
    _, grads_t = torch_loss_and_grads(mlp.params, "relu", X, Y)
    for (gW, gb), (tW, tb) in zip(grads, grads_t):
        np.testing.assert_allclose(gW, tW, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(gb, tb, rtol=1e-12, atol=1e-15)
    assert nn.gradient_check(mlp, X, Y).max_rel_error > 0.01  # finite differences straddle the kink


def test_gradient_check_detects_a_wrong_gradient_and_restores_weights():
    sizes, X, Y = random_problem(2, seed=5)
    mlp = nn.MLP(sizes, activation="tanh", seed=0)
    before = [(W.copy(), b.copy()) for W, b in mlp.params]

    def slightly_wrong(m, X, Y):
        loss, grads = nn.mse_loss_and_grads(m, X, Y)
        grads[0] = (grads[0][0] * 1.01, grads[0][1])
        return loss, grads

    check = nn.gradient_check(mlp, X, Y, loss_fn=slightly_wrong)
    assert 0.005 < check.max_rel_error < 0.02
    for (W, b), (W0, b0) in zip(mlp.params, before):
        np.testing.assert_array_equal(W, W0)
        np.testing.assert_array_equal(b, b0)
    subset = nn.gradient_check(mlp, X, Y, max_entries=10, seed=1)
    assert subset.n_checked == 10 and subset.max_rel_error < 1e-6


def test_gaussian_nll_matches_scipy_and_is_a_scaled_mse():
    sizes, X, Y = random_problem(2, seed=9)
    mlp = nn.MLP(sizes, activation="elu", seed=0)
    sigma = 0.7
    N, m = Y.shape
    Y_hat = mlp.forward(X)
    ref = -sum(multivariate_normal(Y_hat[i], sigma**2 * np.eye(m)).logpdf(Y[i]) for i in range(N))
    nll, g_nll = nn.gaussian_nll_and_grads(mlp, X, Y, sigma=sigma)
    assert nll == pytest.approx(ref, rel=1e-12)
    assert nn.gaussian_nll(Y_hat, Y, sigma) == pytest.approx(ref, rel=1e-12)
    loss, g_mse = nn.mse_loss_and_grads(mlp, X, Y)
    const = N * m * np.log(sigma) + 0.5 * N * m * np.log(2 * np.pi)
    assert nll == pytest.approx(const + N / (2 * sigma**2) * loss, rel=1e-12)
    for (a, b), (c, d) in zip(g_nll, g_mse):
        np.testing.assert_allclose(a, N / (2 * sigma**2) * c, rtol=1e-12)
        np.testing.assert_allclose(b, N / (2 * sigma**2) * d, rtol=1e-12, atol=1e-14)
    assert nn.gradient_check(mlp, X, Y, loss_fn=nn.gaussian_nll_and_grads, sigma=sigma).max_rel_error < 1e-6


# --- initialization ----------------------------------------------------------------------------


def test_glorot_bound_and_statistics_match_torch_xavier():
    fan_in, fan_out = 300, 100
    W = nn.glorot_uniform(fan_in, fan_out, seed=0)
    assert W.shape == (fan_out, fan_in)
    Wt = torch.nn.init.xavier_uniform_(torch.empty(fan_out, fan_in))
    bound = nn.glorot_bound(fan_in, fan_out)
    assert bound == pytest.approx(np.sqrt(6 / (fan_in + fan_out)))
    assert np.abs(W).max() <= bound and Wt.abs().max().item() <= bound
    assert np.abs(W).max() > 0.99 * bound and Wt.abs().max().item() > 0.99 * bound
    assert W.var() == pytest.approx(2 / (fan_in + fan_out), rel=0.03)  # Glorot's target variance
    printed = nn.glorot_bound(fan_in, fan_out, as_printed=True)
    assert printed / bound == pytest.approx(np.sqrt(6))
    Wp = nn.glorot_uniform(fan_in, fan_out, seed=0, as_printed=True)
    assert Wp.var() == pytest.approx(12 / (fan_in + fan_out), rel=0.03)


def test_mlp_init_is_seeded_with_zero_biases():
    a = nn.MLP([4, 16, 8, 3], activation="tanh", seed=0)
    b = nn.MLP([4, 16, 8, 3], activation="tanh", seed=0)
    c = nn.MLP([4, 16, 8, 3], activation="tanh", seed=1)
    d = nn.MLP([4, 16, 8, 3], activation="tanh", seed=np.random.default_rng(0))
    for (Wa, ba), (Wb, bb), (Wc, _), (Wd, _) in zip(a.params, b.params, c.params, d.params):
        np.testing.assert_array_equal(Wa, Wb)
        np.testing.assert_array_equal(Wa, Wd)
        assert not np.array_equal(Wa, Wc)
        np.testing.assert_array_equal(ba, 0.0)
        np.testing.assert_array_equal(ba, bb)
    assert [W.shape for W, _ in a.params] == [(16, 4), (8, 16), (3, 8)]
    assert a.n_params == 16 * 5 + 8 * 17 + 3 * 9


def test_copy_from_params_and_float32():
    mlp = nn.MLP([3, 5, 2], activation="sigmoid", seed=4)
    X = np.random.default_rng(0).normal(size=(6, 3))
    twin = mlp.copy()
    twin.params[0][0][0, 0] += 1.0
    assert mlp.params[0][0][0, 0] != twin.params[0][0][0, 0]
    m32 = nn.MLP.from_params([(W.astype(np.float32), b.astype(np.float32)) for W, b in mlp.params], "sigmoid")
    assert m32.dtype is np.float32 and m32.forward(X).dtype == np.float32
    np.testing.assert_allclose(m32.forward(X), mlp.forward(X), rtol=1e-5, atol=1e-6)
    loss32, grads32 = nn.mse_loss_and_grads(m32, X, np.zeros((6, 2)))
    assert grads32[0][0].dtype == np.float32
    assert loss32 == pytest.approx(nn.mse_loss_and_grads(mlp, X, np.zeros((6, 2)))[0], rel=1e-5)


# --- training ----------------------------------------------------------------------------------


def _regression_problem(n=256, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, size=(n, 2))
    Y = np.stack([np.sin(2 * X[:, 0]) * X[:, 1], np.cos(X[:, 0] + X[:, 1])], axis=1)
    return X, Y


@pytest.mark.parametrize(
    "optimizer, batch_size, epochs",
    [
        (lambda: nn.SGD(lr=0.2), None, 300),  # gradient descent, Eq. 2.1.20
        (lambda: nn.SGD(lr=0.1, lr_final=0.01, decay_steps=400), 16, 40),  # SGD + Eq. 2.1.24
        (lambda: nn.Adam(lr=1e-2), 32, 40),
    ],
    ids=["gd", "sgd-linear-decay", "adam"],
)
def test_training_reduces_the_loss(optimizer, batch_size, epochs):
    X, Y = _regression_problem()
    mlp = nn.MLP([2, 16, 16, 2], activation="tanh", seed=0)
    hist = nn.train(mlp, X, Y, optimizer=optimizer(), epochs=epochs, batch_size=batch_size,
                    weight_decay=1e-5, seed=0, X_val=X[:50], Y_val=Y[:50])
    assert len(hist.epoch_loss) == epochs + 1 and len(hist.val_loss) == epochs + 1
    assert hist.epoch_loss[-1] < 0.1 * hist.epoch_loss[0]
    assert hist.epoch_loss[-1] == pytest.approx(nn.mse_loss_and_grads(mlp, X, Y, 1e-5)[0])
    n_batches = 1 if batch_size is None else -(-len(X) // batch_size)
    assert len(hist.step_loss) == epochs * n_batches


def test_training_is_deterministic():
    X, Y = _regression_problem(64)
    runs = []
    for _ in range(2):
        mlp = nn.MLP([2, 8, 2], activation="relu", seed=3)
        nn.train(mlp, X, Y, optimizer=nn.Adam(1e-2), epochs=3, batch_size=10, seed=5)
        runs.append(mlp.params)
    for (Wa, ba), (Wb, bb) in zip(*runs):
        np.testing.assert_array_equal(Wa, Wb)
        np.testing.assert_array_equal(ba, bb)


@pytest.mark.parametrize("which", ["sgd-linear-decay", "adam", "adam-linear-decay"])
def test_optimizers_match_torch(which):
    """Same weights, same minibatches: the numpy and torch parameter trajectories coincide."""
    X, Y = _regression_problem(96, seed=1)
    mlp = nn.MLP([2, 8, 8, 2], activation="elu", seed=2)
    leaves = [torch.tensor(p.copy(), requires_grad=True) for pair in mlp.params for p in pair]
    if which.startswith("adam"):
        decay = dict(lr_final=3e-4, decay_steps=10) if which == "adam-linear-decay" else {}
        ours = nn.Adam(lr=3e-3, beta1=0.8, beta2=0.99, eps=1e-7, **decay)
        theirs = torch.optim.Adam(leaves, lr=3e-3, betas=(0.8, 0.99), eps=1e-7)
        sched = None
        if decay:
            sched = torch.optim.lr_scheduler.LinearLR(theirs, start_factor=1.0, end_factor=0.1, total_iters=10)
    else:
        ours = nn.SGD(lr=0.1, lr_final=0.02, decay_steps=10)
        theirs = torch.optim.SGD(leaves, lr=0.1)
        sched = torch.optim.lr_scheduler.LinearLR(theirs, start_factor=1.0, end_factor=0.2, total_iters=10)
    batches = nn.minibatch_indices(len(X), 16, seed=0)
    for _ in range(3):  # 3 epochs x 6 minibatches: past the end of the decay
        for idx in next(batches):
            _, grads = nn.mse_loss_and_grads(mlp, X[idx], Y[idx], weight_decay=1e-3)
            assert ours.current_lr() == pytest.approx(theirs.param_groups[0]["lr"], rel=1e-12)
            ours.step(mlp.params, grads)
            theirs.zero_grad()
            a = torch.tensor(X[idx])
            for l in range(0, len(leaves), 2):
                a = F.linear(a, leaves[l], leaves[l + 1])
                a = F.elu(a) if l < len(leaves) - 2 else a
            loss = ((a - torch.tensor(Y[idx])) ** 2).sum(1).mean() + 1e-3 * sum((w**2).sum() for w in leaves[::2])
            loss.backward()
            theirs.step()
            if sched is not None:
                sched.step()
    for p, t in zip([p for pair in mlp.params for p in pair], leaves):
        np.testing.assert_allclose(p, t.detach().numpy(), rtol=1e-9, atol=1e-12)


def test_linear_lr_decay_eq_2_1_24():
    assert nn.linear_lr_decay(0, 1.0, 0.1, 10) == 1.0
    assert nn.linear_lr_decay(5, 1.0, 0.1, 10) == pytest.approx(0.55)
    assert nn.linear_lr_decay(10, 1.0, 0.1, 10) == 0.1
    assert nn.linear_lr_decay(1000, 1.0, 0.1, 10) == 0.1
    sgd = nn.SGD(lr=1.0, lr_final=0.5, decay_steps=2)
    lrs = []
    for _ in range(4):
        lrs.append(sgd.current_lr())
        sgd.step([np.zeros(1)], [np.zeros(1)])
    assert lrs == [1.0, 0.75, 0.5, 0.5]


def test_minibatch_indices_cover_each_epoch():
    stream = nn.minibatch_indices(10, 3, seed=0)
    e1, e2 = next(stream), next(stream)
    assert [len(b) for b in e1] == [3, 3, 3, 1]
    np.testing.assert_array_equal(np.sort(np.concatenate(e1)), np.arange(10))
    assert not np.array_equal(np.concatenate(e1), np.concatenate(e2))
    again = next(nn.minibatch_indices(10, 3, seed=0))
    np.testing.assert_array_equal(np.concatenate(e1), np.concatenate(again))
    np.testing.assert_array_equal(next(nn.minibatch_indices(10, None))[0], np.arange(10))


def test_toy_loss_2d_gradient_and_gd_vs_sgd():
    C = nn.make_toy_samples_2d(256, spread=2.0, seed=0)
    np.testing.assert_allclose(C.mean(axis=0), 0.0, atol=1e-12)
    theta = np.array([[0.3, -0.2], [-1.1, 0.9], [2.0, 1.0]])
    loss, grad = nn.toy_loss_2d(theta, C[:5])
    h = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fd = (nn.toy_loss_2d(theta + e, C[:5])[0] - nn.toy_loss_2d(theta - e, C[:5])[0]) / (2 * h)
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(nn.toy_loss_2d(theta, C)[0], nn.toy_loss_2d(theta)[0], atol=1e-12)
    theta0 = [-2.2, 2.0]
    sgd = lambda: nn.SGD(lr=0.3, lr_final=0.005, decay_steps=300)  # noqa: E731
    gd_path, gd_loss = nn.minimize_path(nn.toy_loss_2d, theta0, C, optimizer=sgd(), n_steps=300)
    assert gd_path.shape == (301, 2) and np.all(np.diff(gd_loss) <= 1e-12)  # GD descends monotonically here
    assert gd_path[-1, 0] < 0  # ...into the local well
    escaped = [
        nn.minimize_path(nn.toy_loss_2d, theta0, C, optimizer=sgd(), n_steps=300, batch_size=4, seed=s)[0][-1, 0] > 0
        for s in range(8)
    ]
    assert sum(escaped) >= 6  # minibatch noise carries most SGD runs to the global well


# --- validation --------------------------------------------------------------------------------


def test_bad_inputs_raise_clear_errors():
    mlp = nn.MLP([3, 4, 2], activation="tanh", seed=0)
    X, Y = np.zeros((5, 3)), np.zeros((5, 2))
    with pytest.raises(ValueError, match=r"X must have shape \(N, 3\).*got \(5, 4\)"):
        mlp.forward(np.zeros((5, 4)))
    with pytest.raises(ValueError, match=r"X\[None, :\]"):
        mlp.forward(np.zeros(3))
    with pytest.raises(ValueError, match="X must be finite"):
        mlp.forward(np.full((2, 3), np.nan))
    with pytest.raises(TypeError, match="X must be a real numeric array"):
        mlp.forward(np.array([["a", "b", "c"]]))
    with pytest.raises(TypeError, match="X must be a real numeric array"):
        mlp.forward(np.ones((2, 3), dtype=complex))
    with pytest.raises(ValueError, match="same number of rows"):
        nn.mse_loss_and_grads(mlp, X, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"Y must have shape \(N, 2\)"):
        nn.mse_loss_and_grads(mlp, X, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="Y must be finite"):
        nn.mse_loss_and_grads(mlp, X, np.full((5, 2), np.inf))
    with pytest.raises(ValueError, match="weight_decay must be >= 0"):
        nn.mse_loss_and_grads(mlp, X, Y, weight_decay=-1.0)
    with pytest.raises(TypeError, match="mlp must be an nn_scratch.MLP"):
        nn.mse_loss_and_grads("net", X, Y)
    with pytest.raises(ValueError, match="unknown activation 'gelu'"):
        nn.MLP([3, 2], activation="gelu")
    with pytest.raises(ValueError, match="unknown activation"):
        nn.activation("softplus", [0.0])
    with pytest.raises(ValueError, match="sizes must be a list"):
        nn.MLP([3])
    with pytest.raises(ValueError, match="sizes must be a list"):
        nn.MLP(3)
    assert nn.MLP(np.array([3, 4, 2])).sizes == (3, 4, 2)  # any sequence of integers will do
    with pytest.raises(ValueError, match=r"sizes\[1\] must be >= 1"):
        nn.MLP([3, 0, 2])
    with pytest.raises(TypeError, match=r"sizes\[1\] must be an integer"):
        nn.MLP([3, 2.5, 2])
    with pytest.raises(TypeError, match="dtype must be float32 or float64"):
        nn.MLP([3, 2], dtype=np.int32)
    with pytest.raises(ValueError, match="unknown init"):
        nn.MLP([3, 2], init="he")
    with pytest.raises(TypeError, match="seed must be"):
        nn.MLP([3, 2], seed=-1)
    with pytest.raises(ValueError, match="alpha must be > 0"):
        nn.MLP([3, 2], activation="elu", alpha=0.0)
    with pytest.raises(ValueError, match=r"params\[1\]\[0\] \(W\) must have 4 columns"):
        nn.MLP.from_params([(np.zeros((4, 3)), np.zeros(4)), (np.zeros((2, 5)), np.zeros(2))])
    with pytest.raises(ValueError, match=r"params\[0\]\[1\] \(b\) must have shape \(4,\)"):
        nn.MLP.from_params([(np.zeros((4, 3)), np.zeros(3))])
    cache = mlp.forward_cache(X)
    with pytest.raises(ValueError, match=r"grad_output must have shape \(5, 2\)"):
        mlp.backward(cache, np.zeros((5, 3)))
    m32 = nn.MLP([3, 2], seed=0, dtype=np.float32)
    with pytest.raises(TypeError, match="needs a float64 MLP"):
        nn.gradient_check(m32, X, Y)
    with pytest.raises(ValueError, match="lr_final and decay_steps must be given together"):
        nn.SGD(lr=0.1, lr_final=0.01)
    with pytest.raises(ValueError, match="beta1 must be in"):
        nn.Adam(beta1=1.0)
    with pytest.raises(ValueError, match="lr must be > 0"):
        nn.SGD(lr=0.0)
    with pytest.raises(TypeError, match="optimizer must be"):
        nn.train(mlp, X, Y, optimizer="adam", epochs=1)
    with pytest.raises(ValueError, match="epochs must be >= 1"):
        nn.train(mlp, X, Y, optimizer=nn.Adam(), epochs=0)
    with pytest.raises(ValueError, match="sigma must be > 0"):
        nn.gaussian_nll(Y, Y, sigma=0.0)
    with pytest.raises(ValueError, match="Y_hat and Y must be"):
        nn.mse(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"theta must have shape \(\.\.\., 2\)"):
        nn.toy_loss_2d(np.zeros(3))
    with pytest.raises(ValueError, match="grad_s must have the shape of s"):
        nn.softmax_backward(np.ones(3) / 3, np.ones(2))
