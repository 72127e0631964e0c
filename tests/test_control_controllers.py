"""DCM and ZMP-CoM controllers (thesis Eqs. 6.1.7–6.1.9) and the closed-loop LIP simulation."""

import numpy as np
import pytest
from scipy.linalg import expm

from adherent_lite.control import (DCMController, ZMPCoMController, plan_dcm, simulate_lip_tracking,
                                   straight_walk)
from adherent_lite.lip import omega_from_height

W = omega_from_height(0.53)
DT = 0.01
PUSH = [(2.5, (0.05, 0.15))]


@pytest.fixture(scope="module")
def traj():
    steps = straight_walk(5, step_length=0.1, ss_duration=0.8, ds_duration=0.4, initial_ds_duration=1.0)
    return plan_dcm(steps, com_height=0.53, dt=DT, t_end=9.0)


def err_norm(result):
    return np.max(np.abs(result.dcm_error), axis=1)  # max-norm: no overflow for diverging runs


# --- DCM controller ----------------------------------------------------------------------------
def test_dcm_controller_law_and_integral():
    c = DCMController(omega=W, dt=DT, kp=(1.5, 2.0), ki=0.5)
    xi, ref, ref_dot = np.array([0.1, -0.05]), np.array([0.08, -0.02]), np.array([0.2, 0.1])
    e = xi - ref
    out1 = c.step(dcm=xi, dcm_ref=ref, dcm_dot_ref=ref_dot)
    assert np.allclose(out1, ref - ref_dot / W + np.array([1.5, 2.0]) * e + 0.5 * DT * e)  # Eq. (6.1.7)
    out2 = c.step(dcm=xi, dcm_ref=ref, dcm_dot_ref=ref_dot)
    assert np.allclose(out2 - out1, 0.5 * DT * e)
    c.reset()
    assert np.allclose(c.step(dcm=xi, dcm_ref=ref, dcm_dot_ref=ref_dot), out1)


@pytest.mark.parametrize("kwargs, match", [
    (dict(kp=1.0), "kp must exceed 1"), (dict(kp=(1.2, 0.8)), "kp must exceed 1"),
    (dict(ki=-0.1), "ki must be >= 0"), (dict(kp=50.0), "too high for dt"),
    (dict(kp=(1.1, 1.2, 1.3)), "per-axis pair"), (dict(kp=np.nan), "finite"),
    (dict(omega=0.0), "omega"), (dict(dt=-0.01), "dt"),
])
def test_dcm_controller_gain_checks(kwargs, match):
    args = dict(omega=W, dt=DT) | kwargs
    with pytest.raises(ValueError, match=match):
        DCMController(**args)


def test_dcm_controller_rejects_bad_signals():
    c = DCMController(omega=W, dt=DT)
    with pytest.raises(ValueError, match="dcm must be a planar"):
        c.step(dcm=[0.0, 0.0, 0.0], dcm_ref=[0, 0], dcm_dot_ref=[0, 0])
    with pytest.raises(ValueError, match="dcm_dot_ref must be finite"):
        c.step(dcm=[0.0, 0.0], dcm_ref=[0, 0], dcm_dot_ref=[np.nan, 0])


def test_sampled_upper_bound_on_kp():
    """With K_i = 0 the sampled loop is stable iff 1 < K_p < coth(ω dt / 2)."""
    bound = 1.0 / np.tanh(W * DT / 2)
    DCMController(omega=W, dt=DT, kp=0.99 * bound)
    with pytest.raises(ValueError, match="too high"):
        DCMController(omega=W, dt=DT, kp=1.01 * bound)


def test_dcm_loop_converges_after_push_and_diverges_for_bad_gains(traj):
    nominal = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT))
    pushed = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT), pushes=PUSH)
    k = np.searchsorted(traj.t, 2.5)
    response = np.linalg.norm(pushed.dcm_error - nominal.dcm_error, axis=1)
    assert response[k] > 0.03 and response[-1] < 0.1 * response[k]  # e^{−ω (kp − 1) t}, kp = 1.1: slow but sure
    assert np.all(np.diff(response[k:]) < 0)
    assert err_norm(nominal).max() < 5e-3  # only the zero-order hold of the feed-forward ZMP
    for kp in (0.5, 1.1 / np.tanh(W * DT / 2)):  # below 1; 10 % above the sampled bound coth(ω dt / 2)
        bad = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT, kp=kp, check_gains=False), pushes=PUSH)
        assert err_norm(bad)[-1] > 10 * err_norm(pushed)[k]
    open_loop = simulate_lip_tracking(traj, pushes=PUSH)
    assert err_norm(open_loop)[-1] > 100.0  # e^{ω t}: the LIP alone diverges


def test_dcm_error_follows_sampled_and_continuous_eq_6_1_8(traj):
    """The push response (pushed − nominal, exact by linearity) equals M^k e0 and approximates Eq. (6.1.8)."""
    for kp, ki in ((1.1, 0.0), (1.6, 1.5)):
        make = lambda: DCMController(W, DT, kp=kp, ki=ki)  # noqa: E731
        diff = (simulate_lip_tracking(traj, dcm_controller=make(), pushes=PUSH).dcm_error
                - simulate_lip_tracking(traj, dcm_controller=make()).dcm_error)
        k0 = np.searchsorted(traj.t, 2.5)
        e0 = diff[k0]
        assert np.allclose(e0, np.array(PUSH[0][1]) / W)  # the kick moves the DCM by Δẋ/ω
        ctrl = make()
        for axis in range(2):
            M = ctrl.sampled_closed_loop(axis)
            state, pred = np.array([e0[axis], 0.0]), []
            for _ in range(len(traj.t) - k0):
                pred.append(state[0])
                state = M @ state
            assert np.allclose(diff[k0:, axis], pred, atol=1e-12)
            # continuous Eq. (6.1.8): d/dt [e, ∫e] = [[ω(1 − kp), −ω ki], [1, 0]] [e, ∫e]
            A = np.array([[W * (1 - kp), -W * ki], [1.0, 0.0]])
            step, state, cont = expm(A * DT), np.array([e0[axis], 0.0]), []  # exact flow at the sample times
            for _ in range(len(traj.t) - k0):
                cont.append(state[0])
                state = step @ state
            assert np.max(np.abs(diff[k0:, axis] - cont)) < 0.03 * abs(e0[axis])


def test_constant_zmp_disturbance_offset_and_integral_rejection(traj):
    d = np.array([0.004, -0.003])
    p_only = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT, kp=1.5), zmp_disturbance=d)
    assert np.allclose(p_only.dcm_error[-1], -d / 0.5, rtol=0.02)  # ė = ω((1 − kp) e − d) ⇒ e∞ = −d/(kp − 1)
    pi = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT, kp=1.5, ki=1.0), zmp_disturbance=d)
    assert np.linalg.norm(pi.dcm_error[-1]) < 0.05 * np.linalg.norm(d / 0.5)


# --- ZMP-CoM controller ------------------------------------------------------------------------
def test_zmp_com_law_and_euler_integration():
    c = ZMPCoMController(omega=W, dt=DT, k_com=5.0, k_zmp=(1.0, 2.0))
    args = dict(com=[0.01, 0.0], zmp=[0.02, -0.01], com_ref=[0.0, 0.01], com_dot_ref=[0.1, 0.0], zmp_ref=[0.0, 0.0])
    u = c.step(**args)
    expected = np.array([0.1, 0.0]) - np.array([1.0, 2.0]) * (np.zeros(2) - [0.02, -0.01]) + 5.0 * (np.array([0.0, 0.01]) - [0.01, 0.0])
    assert np.allclose(u, expected)  # Eq. (6.1.9)
    assert np.allclose(c.com_cmd, np.array([0.01, 0.0]) + DT * u)
    u2 = c.step(**args)
    assert np.allclose(c.com_cmd, np.array([0.01, 0.0]) + DT * (u + u2))
    assert np.allclose(c.command(**args), u)
    c.reset([1.0, 1.0])
    c.step(**args)
    assert np.allclose(c.com_cmd, np.array([1.0, 1.0]) + DT * u)


@pytest.mark.parametrize("kwargs", [dict(k_zmp=0.0), dict(k_zmp=-1.0), dict(k_com=0.5, k_zmp=1.0), dict(k_com=(4.0, 1.0))])
def test_zmp_com_gain_checks(kwargs):
    with pytest.raises(ValueError, match="0 < k_zmp < k_com"):
        ZMPCoMController(omega=W, dt=DT, **kwargs)


def test_thesis_condition_is_only_sufficient():
    default = ZMPCoMController(omega=W, dt=DT)
    assert not default.thesis_conditions_hold()  # K_CoM = 4 < ω ≈ 4.30
    assert ZMPCoMController(omega=W, dt=DT, k_com=5.0).thesis_conditions_hold()


def test_cascade_converges_with_defaults_and_diverges_for_bad_gains(traj):
    good = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT), zmp_com_controller=ZMPCoMController(W, DT),
                                 pushes=PUSH)
    k = np.searchsorted(traj.t, 2.5)
    assert err_norm(good)[-1] < 1e-3 * err_norm(good)[k]
    # the commanded velocity is what the simulated robot does next, and the CoM follows the Euler command
    assert np.allclose(good.com_dot[1:], good.com_dot_cmd[:-1] + np.where(np.arange(1, len(traj.t))[:, None] == k,
                                                                          np.array(PUSH[0][1]), 0.0))
    for gains in (dict(k_zmp=-0.5), dict(k_com=-1.0, k_zmp=0.5)):
        bad = simulate_lip_tracking(traj, dcm_controller=DCMController(W, DT),
                                    zmp_com_controller=ZMPCoMController(W, DT, check_gains=False, **gains), pushes=PUSH)
        assert err_norm(bad)[-1] > 10 * err_norm(good)[k]


def test_zmp_com_loop_alone_matches_its_error_dynamics(traj):
    """Plan ZMP as reference: (k_zmp/ω²) ë + ė + (k_com − k_zmp) e = 0; compare the decay rate after a push."""
    for k_com, k_zmp in ((4.0, 1.0), (2.0, 0.5)):
        make = lambda: ZMPCoMController(W, DT, k_com=k_com, k_zmp=k_zmp)  # noqa: E731
        diff = (simulate_lip_tracking(traj, zmp_com_controller=make(), pushes=PUSH).com
                - simulate_lip_tracking(traj, zmp_com_controller=make()).com)
        roots = np.roots([k_zmp / W**2, 1.0, k_com - k_zmp])
        slow = np.max(roots.real)
        k0 = np.searchsorted(traj.t, 2.5)
        seg = np.abs(diff[k0 + 100 : k0 + 250, 0])
        rate = np.polyfit(traj.t[k0 + 100 : k0 + 250], np.log(seg), 1)[0]
        assert rate == pytest.approx(slow, rel=0.1)  # continuous analysis vs the sampled loop at 100 Hz
    unstable = simulate_lip_tracking(traj, zmp_com_controller=ZMPCoMController(W, DT, k_com=0.5, k_zmp=1.0,
                                                                                check_gains=False), pushes=PUSH)
    assert np.linalg.norm(unstable.com[-1] - traj.com[-1]) > 0.2


# --- simulation input checks --------------------------------------------------------------------
def test_simulation_rejects_bad_input(traj):
    with pytest.raises(TypeError, match="DCMTrajectory"):
        simulate_lip_tracking(traj.dcm)
    with pytest.raises(ValueError, match="differs from the plan sample time"):
        simulate_lip_tracking(traj, dcm_controller=DCMController(W, 0.005))
    with pytest.raises(TypeError, match="must be a ZMPCoMController"):
        simulate_lip_tracking(traj, zmp_com_controller=DCMController(W, DT))
    with pytest.raises(ValueError, match="zmp_disturbance"):
        simulate_lip_tracking(traj, zmp_disturbance=np.zeros(3))
    with pytest.raises(ValueError, match="pushes"):
        simulate_lip_tracking(traj, pushes=[(1.0, (0.1,))])
    with pytest.raises(ValueError, match="after the end"):
        simulate_lip_tracking(traj, pushes=[(100.0, (0.1, 0.0))])
