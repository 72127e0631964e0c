"""Whole-body QP of thesis Eq. (6.2.2): hard tasks, soft-task trade-off, infeasibility, cvxpy oracle."""

import cvxpy as cp
import numpy as np
import pytest

from adherent_lite.checks import as_rng
from adherent_lite.control.wholebody_qp import SOLVERS, FootTarget, QPGains, QPInfeasibleError, WholeBodyQP, tilt_error
from adherent_lite.envs.config import postural_configuration
from adherent_lite.kinematics import Kinematics
from adherent_lite.rigid import exp_so3
from adherent_lite.robots import icub

CHEST_UP = np.array([0.0, 1.0, 0.0])  # chest y is vertical when the torso is upright


@pytest.fixture(scope="module")
def setup():
    robot = icub()
    kin = Kinematics.from_robot(robot)
    s0 = postural_configuration(robot)
    H = np.eye(4)
    H[:3, :3] = np.diag([-1.0, -1.0, 1.0])
    H[2, 3] = 0.6
    return robot, kin, s0, H


def make_qp(setup, solver="daqp", **kw):
    robot, kin, s0, H = setup
    kin.update(H, s0)
    return WholeBodyQP(kin, robot.joint_indices("controlled"), 0.01, robot.lower_limits, robot.upper_limits,
                       torso_up=CHEST_UP, solver=solver, **kw)


def random_targets(setup, rng, scale=0.01):
    """Feasible targets: small offsets of the current feet poses and CoM, small reference velocities."""
    robot, kin, s0, _ = setup
    feet = []
    for f in ("l_sole", "r_sole"):
        Hf = kin.frame_pose(f)
        Hf[:3, :3] = exp_so3(rng.normal(0, scale, 3)) @ Hf[:3, :3]
        Hf[:3, 3] += rng.normal(0, scale, 3)
        feet.append(FootTarget(Hf, rng.normal(0, scale, 6)))
    return (feet, kin.com() + rng.normal(0, scale, 3), rng.normal(0, scale, 3),
            s0 + rng.normal(0, 5 * scale, 32), rng.normal(0, scale, 32))


def oracle(P, q, A, b, lb, ub):
    x = cp.Variable(len(q))
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(P)) + q @ x), [A @ x == b, x[6:] >= lb, x[6:] <= ub])
    prob.solve(solver=cp.CLARABEL)
    return prob.status, x.value


@pytest.mark.parametrize("solver", SOLVERS)
def test_hard_tasks_hold_and_match_cvxpy(setup, solver):
    qp = make_qp(setup, solver)
    rng = as_rng(0)
    for _ in range(3):
        targets = random_targets(setup, rng)
        nu = qp.solve(*targets)
        P, q, A, b, lb, ub = qp.build(*targets)
        x = nu[qp.columns]
        assert np.abs(A @ x - b).max() < 1e-6  # both feet SE(3) and CoM (Eqs. 6.1.15, 6.1.12b)
        assert np.all(x[6:] >= lb - 1e-6) and np.all(x[6:] <= ub + 1e-6)
        status, x_ref = oracle(P, q, A, b, lb, ub)
        assert status == "optimal"
        assert np.abs(x - x_ref).max() < 1e-4
        uncontrolled = np.setdiff1d(np.arange(32), qp.controlled)
        assert np.all(nu[6 + uncontrolled] == 0)


def test_hard_task_targets_are_the_thesis_laws(setup):
    """b of the CoM rows is ẋ_ref + K (x_ref − x) (Eq. 6.1.13 / m); foot rows Eqs. (6.1.16)–(6.1.17)."""
    robot, kin, s0, _ = setup
    qp = make_qp(setup, gains=QPGains(com=2.0, foot_linear=3.0, foot_angular=5.0))
    feet, com_ref, com_dot_ref, s_ref, s_dot_ref = random_targets(setup, as_rng(1))
    _, _, A, b, _, _ = qp.build(feet, com_ref, com_dot_ref, s_ref, s_dot_ref)
    assert np.allclose(b[-3:], com_dot_ref + 2.0 * (com_ref - kin.com()))
    Hl = kin.frame_pose("l_sole")
    assert np.allclose(b[:3], feet[0].velocity[:3] + 3.0 * (feet[0].pose[:3, 3] - Hl[:3, 3]))
    rotation_error = feet[0].pose[:3, :3] @ Hl[:3, :3].T
    assert np.allclose(exp_so3((b[3:6] - feet[0].velocity[3:]) / 5.0), rotation_error)


def test_soft_weights_trade_off(setup):
    """A postural that pitches the torso conflicts with the upright-torso task: the heavier one wins."""
    robot, kin, s0, _ = setup
    feet = [FootTarget(kin.update(setup[3], s0).frame_pose(f)) for f in ("l_sole", "r_sole")]
    s_ref = s0.copy()
    s_ref[robot.joint_index("torso_pitch")] += 0.3
    residuals = []
    for w_torso in (0.1, 10.0, 1000.0):
        qp = make_qp(setup, gains=QPGains(torso_weight=w_torso))
        nu = qp.solve(feet, kin.com(), np.zeros(3), s_ref, np.zeros(32))
        x = nu[qp.columns]
        J_t = kin.jacobian("chest")[3:5, qp.columns]
        w_star = 10.0 * tilt_error(kin.frame_pose("chest")[:3, :3], CHEST_UP)[:2]
        s_dot_star = 7.0 * (s_ref - s0)[qp.controlled]
        residuals.append((np.linalg.norm(J_t @ x - w_star), np.linalg.norm(x[6:] - s_dot_star)))
    torso, postural = np.array(residuals).T
    assert torso[0] > torso[1] > torso[2] and postural[0] < postural[1] < postural[2]


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_targets_raise(setup, solver):
    """A CoM velocity of 20 m/s needs joint velocities far beyond the bounds: the solver says so."""
    _, kin, s0, _ = setup
    qp = make_qp(setup, solver)
    feet = [FootTarget(kin.frame_pose(f)) for f in ("l_sole", "r_sole")]
    with pytest.raises(QPInfeasibleError, match=solver):
        qp.solve(feet, kin.com(), [20.0, 0.0, 0.0], s0, np.zeros(32))


def test_warm_start_gives_the_same_answer(setup):
    qp = make_qp(setup, "daqp")
    targets = random_targets(setup, as_rng(3))
    first = qp.solve(*targets)
    assert np.allclose(qp.solve(*targets), first, atol=1e-9)


@pytest.mark.parametrize("bad, match", [
    (dict(com_ref=[np.nan, 0, 0]), "com_ref"), (dict(s_ref=np.zeros(3)), "s_ref"),
])
def test_bad_references_name_the_argument(setup, bad, match):
    _, kin, s0, _ = setup
    qp = make_qp(setup)
    args = dict(feet_targets=[FootTarget(kin.frame_pose(f)) for f in ("l_sole", "r_sole")], com_ref=kin.com(),
                com_dot_ref=np.zeros(3), s_ref=s0, s_dot_ref=np.zeros(32))
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        qp.solve(**args)


def test_bad_construction(setup):
    with pytest.raises(ValueError, match="solver"):
        make_qp(setup, "gurobi")
    with pytest.raises(ValueError, match="frame"):
        make_qp(setup, torso_frame="no_such_frame")


def test_daqp_solves_a_qp_whose_hessian_has_no_base_cost(setup):
    """Without the torso task the base block of P is only the regularization: still solved, as cvxpy does."""
    qp = make_qp(setup, "daqp", gains=QPGains(torso_weight=0.0))
    targets = random_targets(setup, as_rng(4))
    x = qp.solve(*targets)[qp.columns]
    status, x_ref = oracle(*qp.build(*targets))
    assert status == "optimal" and np.abs(x - x_ref).max() < 1e-4


def test_torso_off_equals_zero_torso_weight(setup):
    """Thesis §6.3.2: crouching switches the torso roll/pitch task off."""
    from dataclasses import replace

    robot, kin, s0, H = setup
    qp = make_qp(setup)
    args = ([FootTarget(kin.frame_pose(f)) for f in ("l_sole", "r_sole")], kin.com(), np.zeros(3), s0, np.zeros(32))
    off = qp.build(*args, torso=False)
    oracle = make_qp(setup, gains=replace(QPGains(), torso_weight=0.0)).build(*args)
    for a, b in zip(off, oracle):
        assert np.allclose(a, b)
    assert not np.allclose(off[0], qp.build(*args)[0])
    share = qp.build(*args, torso=0.3)  # a share of the weight (the return after a crouch)
    oracle = make_qp(setup, gains=replace(QPGains(), torso_weight=0.3 * QPGains().torso_weight)).build(*args)
    for a, b in zip(share, oracle):
        assert np.allclose(a, b)
    for bad in (1.5, -0.1, float("nan"), "yes", None):
        with pytest.raises(ValueError, match="torso must be True, False or a weight share"):
            qp.build(*args, torso=bad)

