"""DCM planner (thesis §6.1.1): dynamics, continuity, boundary conditions, CoM, generality, errors."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adherent_lite import lip
from adherent_lite.control import DCMPlan, Footstep, contact_schedule, plan_dcm, straight_walk

# iCub v2.7 sole rectangle in the l_sole frame (robots.icub().sole_rectangle("left"), checked below).
LEFT_RECT = np.array([[0.1065, 0.041], [-0.0535, 0.041], [-0.0535, -0.031], [0.1065, -0.031]])


def random_plan(rng, n_swings=6):
    """A general plan: random timings, positions, yaws; sometimes the same foot steps twice in a row."""
    pos = {"left": np.array([0.0, 0.08]), "right": np.array([0.0, -0.08])}
    rows = {f: [[pos[f].copy(), 0.0, 0.0, math.inf]] for f in pos}  # [xy, yaw, t_on, t_off]
    t, foot = rng.uniform(0.3, 1.5), "right"
    for _ in range(n_swings):
        ss, ds = rng.uniform(0.4, 1.2), rng.uniform(0.1, 0.6)
        rows[foot][-1][3] = t
        other = "left" if foot == "right" else "right"
        yaw = rng.uniform(-0.4, 0.4)
        side = np.array([-np.sin(yaw), np.cos(yaw)]) * (0.16 if foot == "left" else -0.16)
        new = pos[other] + side + rng.uniform(-0.05, 0.2) * np.array([np.cos(yaw), np.sin(yaw)])
        rows[foot].append([new, yaw, t + ss, math.inf])
        pos[foot] = new
        t += ss + ds
        foot = other if rng.uniform() > 0.2 else foot
    return [Footstep(f, tuple(xy), yaw, a, b) for f in rows for xy, yaw, a, b in rows[f]]


PLANS = [("straight", straight_walk(5, step_length=0.1, ss_duration=0.8, ds_duration=0.4, initial_ds_duration=1.0))]
PLANS += [(f"random{seed}", random_plan(np.random.default_rng(seed))) for seed in range(4)]


@pytest.fixture(scope="module", params=PLANS, ids=[p[0] for p in PLANS])
def planned(request):
    steps = request.param[1]
    return steps, plan_dcm(steps, com_height=0.53, dt=1e-3)


def test_single_support_dcm_obeys_lip_dynamics(planned):
    """ξ̇ = ω(ξ − x_ZMP) with the ZMP on the stance foot, checked by central differences."""
    steps, traj = planned
    w, dt = traj.omega, traj.dt
    sched = traj.plan.schedule
    num = (traj.dcm[2:] - traj.dcm[:-2]) / (2 * dt)
    for k, ph in enumerate(sched.phases):
        if ph.kind != "SS":
            continue
        inner = np.flatnonzero(traj.phase[1:-1] == k)[2:-2]  # away from the boundaries
        stance = steps[ph.contacts[0]].xy
        assert np.allclose(num[inner], w * (traj.dcm[1:-1][inner] - stance), rtol=1e-4, atol=1e-6)
        assert np.allclose(traj.zmp[1:-1][inner], stance, atol=1e-12)


def test_dcm_velocity_matches_numerical_derivative_everywhere(planned):
    _, traj = planned
    num = (traj.dcm[2:] - traj.dcm[:-2]) / (2 * traj.dt)
    assert np.max(np.abs(num - traj.dcm_dot[1:-1])) < 2e-3  # O(dt) only across the C¹ junctions


def test_dcm_is_c1_at_every_phase_boundary(planned):
    _, traj = planned
    plan = traj.plan
    eps = 1e-9
    bounds = [p.t_start for p in plan.schedule.phases[1:]] + [plan.t_end]
    for tb in bounds:
        s = plan.sample(np.array([tb - eps, tb + eps]))
        assert np.allclose(s.dcm[0], s.dcm[1], atol=1e-8)
        assert np.allclose(s.dcm_dot[0], s.dcm_dot[1], atol=1e-7)
        assert np.allclose(s.zmp[0], s.zmp[1], atol=1e-7)  # C¹ DCM ⇒ continuous ZMP
        assert np.allclose(s.com[0], s.com[1], atol=1e-8)


def test_boundary_conditions(planned):
    steps, traj = planned
    sched = traj.plan.schedule
    start_mid, final_mid = sched.midpoint(sched.phases[0]), sched.midpoint(sched.phases[-1])
    assert np.allclose(traj.dcm[0], start_mid) and np.allclose(traj.com[0], start_mid)
    assert np.allclose(traj.dcm_dot[0], 0.0)
    assert traj.plan.t_end - traj.dt < traj.t[-1] <= traj.plan.t_end
    end = traj.plan.sample(np.array([traj.plan.t_end]))
    assert np.allclose(end.dcm, final_mid, atol=1e-12) and np.allclose(end.dcm_dot, 0.0, atol=1e-12)
    # Eq. (6.1.2) with α = 0.5 ends the last single support's virtual step at the final midpoint
    assert np.allclose(traj.plan.ss_eos[-1], final_mid)


def test_measured_initial_com_is_the_initial_dcm():
    steps = PLANS[0][1]
    traj = plan_dcm(steps, 0.53, 0.01, initial_com=(0.02, -0.01))
    assert np.allclose(traj.dcm[0], [0.02, -0.01]) and np.allclose(traj.com[0], [0.02, -0.01])
    assert np.allclose(traj.dcm_dot[0], 0.0)


def test_backward_recursion_of_eq_6_1_1(planned):
    _, traj = planned
    plan, w = traj.plan, traj.omega
    T, zmp, ios, eos = plan.virtual_times, plan.ss_zmp, plan.ss_ios, plan.ss_eos
    assert np.allclose(ios[1:], eos[:-1])  # instantaneous virtual transitions
    for j in range(1, len(T)):
        assert np.allclose(zmp[j] + np.exp(w * (T[j - 1] - T[j])) * (eos[j] - zmp[j]), ios[j])
    # inside each SS the sampled DCM lies on the exponential of its step
    for j, ph in enumerate(plan.schedule.single_supports):
        tt = np.linspace(ph.t_start, ph.t_end, 5)
        assert np.allclose(plan.sample(tt).dcm, zmp[j] + np.exp(w * (tt[:, None] - T[j])) * (eos[j] - zmp[j]))


def test_alpha_last_weights_the_last_two_zmps():
    steps = PLANS[0][1]
    plan = DCMPlan(steps, 0.53, alpha_last=0.2)
    sched = plan.schedule
    last_ss = sched.single_supports[-1]
    (landing,) = set(sched.phases[-1].contacts) - set(last_ss.contacts)
    expected = 0.2 * steps[landing].xy + 0.8 * steps[last_ss.contacts[0]].xy
    assert np.allclose(plan.ss_eos[-1], expected)
    assert np.allclose(plan.sample(np.array([plan.t_end])).dcm[0], sched.midpoint(sched.phases[-1]))


def test_zmp_inside_stance_foot_polygon_in_single_support(planned):
    steps, traj = planned
    sched = traj.plan.schedule
    checked = 0
    for k, ph in enumerate(sched.phases):
        if ph.kind != "SS":
            continue
        s = steps[ph.contacts[0]]
        rect = LEFT_RECT if s.foot == "left" else LEFT_RECT * [1, -1]
        poly = lip.SupportPolygon(lip.place_points(rect, s.position, s.yaw), margin=0.02)
        assert np.all(poly.contains(traj.zmp[traj.phase == k]))
        checked += np.sum(traj.phase == k)
    assert checked > 1000


def test_zmp_inside_both_feet_polygon_in_double_support(planned):
    """In double support the ZMP moves from foot to foot inside the hull of both soles (1 cm margin)."""
    steps, traj = planned
    checked = 0
    for k, ph in enumerate(traj.plan.schedule.phases):
        if ph.kind != "DS":
            continue
        feet = [lip.place_points(LEFT_RECT if steps[i].foot == "left" else LEFT_RECT * [1, -1], steps[i].position,
                                 steps[i].yaw) for i in ph.contacts]
        assert np.all(lip.SupportPolygon(feet, margin=0.01).contains(traj.zmp[traj.phase == k])), ph
        checked += np.sum(traj.phase == k)
    assert checked > 500


def test_left_rectangle_constant_matches_the_robot():
    robots = pytest.importorskip("adherent_lite.robots")
    rect = robots.icub().sole_rectangle("left")
    assert np.allclose(rect.corners()[:, :2], LEFT_RECT)
    right = robots.icub().sole_rectangle("right").corners()[:, :2]
    assert np.allclose(np.sort(right, axis=0), np.sort(LEFT_RECT * [1, -1], axis=0))  # mirror image


def test_com_is_exact_solution_of_eq_1_3_26(planned):
    _, traj = planned
    w, plan = traj.omega, traj.plan
    sel = slice(0, None, 50)
    sol = solve_ivp(lambda t, x: -w * (x - plan.sample(np.array([t])).dcm[0]), (traj.t[0], traj.t[-1]),
                    traj.com[0], t_eval=traj.t[sel], rtol=1e-11, atol=1e-13, max_step=0.02)
    assert np.allclose(sol.y.T, traj.com[sel], atol=1e-8)
    # and (CoM, ZMP) satisfy the LIP: ẍ = ω²(x − x_ZMP) (Eq. 1.3.5)
    acc = (traj.com[2:] - 2 * traj.com[1:-1] + traj.com[:-2]) / traj.dt**2
    smooth = np.convolve(np.diff(traj.phase) != 0, np.ones(5), mode="same")[1:] == 0  # away from junctions
    assert np.allclose(acc[smooth], w**2 * (traj.com[1:-1] - traj.zmp[1:-1])[smooth], atol=1e-4)


def test_sampling_rate_does_not_change_the_plan():
    steps = PLANS[1][1]
    fine, coarse = plan_dcm(steps, 0.53, 1e-3), plan_dcm(steps, 0.53, 0.02)
    idx = np.round((coarse.t - fine.t[0]) / 1e-3).astype(int)
    for name in ("dcm", "dcm_dot", "zmp", "com", "com_dot"):
        assert np.allclose(getattr(fine, name)[idx], getattr(coarse, name), atol=1e-12), name


def test_samples_after_the_plan_rest_at_the_final_midpoint():
    steps = PLANS[0][1]
    traj = plan_dcm(steps, 0.53, 0.01, t_end=12.0)
    tail = traj.t > traj.plan.t_end
    assert np.allclose(traj.dcm[tail], traj.dcm[-1]) and np.allclose(traj.dcm_dot[tail], 0.0)
    assert np.linalg.norm(traj.com[-1] - traj.dcm[-1]) < 1e-6  # the CoM settles on the DCM
    assert np.all(traj.phase[tail] == len(traj.plan.schedule.phases) - 1)
    assert np.array_equal(traj.single_support, traj.phase % 2 == 1)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(com_height=0.0), ValueError, "com_height"),
        (dict(com_height=np.nan), ValueError, "com_height"),
        (dict(dt=0.0), ValueError, "dt must be a positive"),
        (dict(dt=np.nan), ValueError, "dt must be a positive"),
        (dict(dt=100.0), ValueError, "longer than the plan"),
        (dict(alpha_last=1.5), ValueError, "alpha_last"),
        (dict(ds_split=-0.1), ValueError, "ds_split"),
        (dict(final_ds_duration=0.0), ValueError, "final_ds_duration"),
        (dict(initial_com=(0.0, 0.0, 0.5)), ValueError, "initial_com"),
        (dict(initial_com=(np.nan, 0.0)), ValueError, "initial_com"),
        (dict(t_end=-1.0), ValueError, "t_end"),
        (dict(t_end="late"), TypeError, "t_end"),
    ],
)
def test_plan_dcm_rejects_bad_arguments(kwargs, error, match):
    args = dict(com_height=0.53, dt=0.01) | kwargs
    with pytest.raises(error, match=match):
        plan_dcm(PLANS[0][1], **args)


def test_sample_rejects_times_before_start_and_bad_plans():
    plan = DCMPlan(PLANS[0][1], 0.53)
    with pytest.raises(ValueError, match="plan start"):
        plan.sample(np.array([-0.1, 0.0]))
    with pytest.raises(ValueError, match="1D"):
        plan.sample(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="overlapping"):
        plan_dcm(PLANS[0][1] + [Footstep("left", (1.0, 0.08), t_on=20.0)], 0.53, 0.01)
    assert contact_schedule(PLANS[0][1]) == plan.schedule
