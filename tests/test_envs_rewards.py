"""RBF kernels (thesis Eqs. 4.1.5-4.1.8), the 12 reward terms of Table 4.2 and the observation layout."""

import numpy as np
import pytest

from adherent_lite import lip
from adherent_lite.envs import observation as ob
from adherent_lite.envs import rewards as rw
from adherent_lite.robots import icub

MASS = 33.0
HALF_WEIGHT = 0.5 * MASS * lip.GRAVITY
EPS = rw.DEFAULT_EPSILON
# Two flat feet side by side (sole patches 0.16 x 0.072 m), centred at y = +-0.07.
LEFT = np.array([[0.11, 0.106], [-0.05, 0.106], [-0.05, 0.034], [0.11, 0.034]])
RIGHT = LEFT * [1, -1]
SP_CENTER = np.array([0.03, 0.0])


def ideal(**changes) -> rw.RewardMeasurements:
    """Standing still in double support, exactly on every target of Table 4.2."""
    postural = np.linspace(-0.3, 0.3, 23)
    m = rw.RewardMeasurements(
        joint_torques=np.zeros(23), action=np.zeros(23), joint_positions=postural.copy(), postural=postural,
        com_position=np.array([*SP_CENTER, 0.54]), com_velocity=np.zeros(3), centroidal_momentum=np.zeros(6),
        contact_left=True, contact_right=True, force_left=HALF_WEIGHT, force_right=HALF_WEIGHT,
        cop_left=np.array([0.03, 0.07, 0.0]), cop_right=np.array([0.03, -0.07, 0.0]),
        foot_center_left=np.array([0.03, 0.07, 0.0]), foot_center_right=np.array([0.03, -0.07, 0.0]),
        foot_up_left=1.0, foot_up_right=1.0, links_in_contact=False, support_points=np.vstack([LEFT, RIGHT]))
    for k, v in changes.items():
        setattr(m, k, v)
    return m


def reward(**changes) -> rw.RewardBreakdown:
    return rw.push_recovery_reward(ideal(**changes), MASS)


# --- kernels -----------------------------------------------------------------------------------
def test_kernel_unit_at_target_and_epsilon_at_cutoff():
    rng = np.random.default_rng(0)
    for _ in range(20):
        x_star = rng.normal(size=4)
        cutoff, eps = rng.uniform(0.01, 10), rng.uniform(1e-4, 0.5)
        direction = rng.normal(size=4)
        x_c = x_star + cutoff * direction / np.linalg.norm(direction)
        assert rw.rbf_kernel(x_star, x_star, cutoff, eps) == 1.0  # Eq. (4.1.6)
        assert rw.rbf_kernel(x_c, x_star, cutoff, eps) == pytest.approx(eps, rel=1e-12)  # Eq. (4.1.8)
        d = rng.uniform(0, 3 * cutoff)
        closed_form = np.exp(np.log(eps) * d**2 / cutoff**2)
        x = x_star + d * direction / np.linalg.norm(direction)
        assert rw.rbf_kernel(x, x_star, cutoff, eps) == pytest.approx(closed_form, rel=1e-12)
    d = np.linspace(0, 5, 50)
    k = rw.rbf_kernel_of_distance(d, cutoff=1.0)
    assert np.all(np.diff(k) < 0) and np.all((k > 0) & (k <= 1))


def test_bandwidth_erratum_eq_4_1_7():
    """The printed gamma = ln(eps)/x_c^2 is negative: the kernel would exceed 1 and equal 1/eps at the cutoff."""
    eps, cutoff = 0.01, 0.5
    printed = np.log(eps) / cutoff**2
    assert printed < 0
    assert np.exp(-printed * cutoff**2) == pytest.approx(1 / eps)  # contradicts Eqs. (4.1.5) and (4.1.8)
    assert rw.rbf_bandwidth(cutoff, eps) == pytest.approx(-printed)
    assert np.exp(-rw.rbf_bandwidth(cutoff, eps) * cutoff**2) == pytest.approx(eps)


def test_kernel_input_errors():
    with pytest.raises(ValueError, match="cutoff must be > 0"):
        rw.rbf_kernel(1.0, 0.0, cutoff=0.0)
    with pytest.raises(ValueError, match="epsilon must be in"):
        rw.rbf_bandwidth(1.0, 1.5)
    with pytest.raises(ValueError, match="finite"):
        rw.rbf_kernel([np.nan, 0.0], 0.0, 1.0)
    with pytest.raises(ValueError, match="x_star must be a scalar or have the shape"):
        rw.rbf_kernel([1.0, 2.0], [1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="distance must be >= 0"):
        rw.rbf_kernel_of_distance(-1.0, 1.0)


# --- Table 4.2 -----------------------------------------------------------------------------------
def test_table_matches_thesis():
    rows = {t.name: t for t in rw.TABLE_4_2}
    assert len(rows) == 12
    expected = {  # name: (weight summed over the feet, cutoff, SS, DS)
        "joint_torques": (5, 10.0, True, True), "joint_velocities": (2, 1.0, True, True),
        "postural": (10, 0.13, False, True), "com_projection": (10, None, False, True),
        "horizontal_com_velocity": (2, 0.5, False, True), "vertical_com_velocity": (2, 1.0, True, True),
        "centroidal_momentum": (1, 50.0, True, True), "feet_contact_forces": (8, "mg/2", True, True),
        "feet_cops": (20, 0.3, True, True), "feet_orientation": (3, 0.01, True, True),
        "feet_in_contact": (2, None, True, True), "links_in_contact": (-10, None, True, True)}
    for name, (w, c, ss, ds) in expected.items():
        t = rows[name]
        assert (t.weight, t.cutoff, t.ss, t.ds) == (w, c, ss, ds), name
    table = rw.reward_table(MASS)
    assert table[7]["cutoff"] == pytest.approx(HALF_WEIGHT)


def test_ideal_state_earns_every_positive_weight():
    b = reward()
    assert b.double_support and b.com_in_support_polygon
    np.testing.assert_allclose(b.support_polygon_center, SP_CENTER)
    for name, k in b.kernels.items():
        assert k == (0.0 if name == "links_in_contact" else 1.0), name
    assert b.total == pytest.approx(sum(t.weight for t in rw.TABLE_4_2 if t.weight > 0)) == 65.0
    assert sum(b.weighted.values()) == pytest.approx(b.total)


@pytest.mark.parametrize("change, term", [
    (dict(joint_torques=np.full(23, 10.0)), "joint_torques"),                       # RMS of tau_step = 10 Nm
    (dict(action=np.r_[0.6, -0.8, np.zeros(21)]), "joint_velocities"),             # ||a|| = 1 rad/s
    (dict(com_velocity=np.array([0.0, 0.0, -1.0])), "vertical_com_velocity"),       # |v_z| = 1 m/s
    (dict(centroidal_momentum=np.r_[np.sqrt(30.0), 0, 0, np.sqrt(20.0), 0, 0]), "centroidal_momentum"),  # 30 + 20
    (dict(foot_up_left=0.99, foot_up_right=0.99), "feet_orientation"),
    (dict(cop_left=np.array([0.33, 0.07, 0.0]), cop_right=np.array([0.03, -0.37, 0.0])), "feet_cops"),
    (dict(force_left=0.0, force_right=2 * HALF_WEIGHT), "feet_contact_forces"),     # |f - mg/2| = mg/2
])
def test_each_term_reaches_epsilon_at_its_cutoff(change, term):
    b = reward(**change)
    assert b.kernels[term] == pytest.approx(EPS, rel=1e-9)
    weight = next(t.weight for t in rw.TABLE_4_2 if t.name == term)
    assert b.weighted[term] == pytest.approx(weight * EPS)
    others = {k: v for k, v in b.kernels.items() if k not in (term, "links_in_contact", "postural",
                                                                 "horizontal_com_velocity")}
    assert all(v == pytest.approx(1.0) for v in others.values()), others


def test_torque_readings():
    """Default: the per-joint RMS of tau_step against the 10 Nm cutoff; "norm": the literal ||tau_step||."""
    m_lit = ideal(joint_torques=np.r_[6.0, 8.0, np.zeros(21)])  # norm 10 Nm, RMS 10 / sqrt(23) Nm
    literal = rw.push_recovery_reward(m_lit, MASS, torque_reading="norm")
    assert literal.kernels["joint_torques"] == pytest.approx(EPS, rel=1e-9)
    rms = rw.push_recovery_reward(m_lit, MASS)
    assert rms.kernels["joint_torques"] == pytest.approx(EPS ** (1 / 23), rel=1e-9)
    with pytest.raises(ValueError, match="torque_reading"):
        rw.push_recovery_reward(m_lit, MASS, torque_reading="max")


def test_postural_uses_the_norm_of_the_joint_error():
    postural = ideal().postural
    err = np.zeros(23)
    err[[0, 5, 9]] = [0.07, 0.1, 0.04]  # norm 0.1285...
    b = reward(joint_positions=postural + err * 0.13 / np.linalg.norm(err))
    assert b.kernels["postural"] == pytest.approx(EPS)


def test_horizontal_com_velocity_target_points_to_the_support_polygon_centre():
    """Erratum of Table 4.2: the target is omega (p_SP - p_CoM^xy), as the text says, not its opposite."""
    com = np.array([SP_CENTER[0] + 0.04, 0.01, 0.5])
    omega = np.sqrt(lip.GRAVITY / com[2])
    toward_center = np.r_[omega * (SP_CENTER - com[:2]), 0.0]
    b = reward(com_position=com, com_velocity=toward_center)
    assert b.kernels["horizontal_com_velocity"] == pytest.approx(1.0)
    printed_sign = reward(com_position=com, com_velocity=-toward_center).kernels["horizontal_com_velocity"]
    distance = 2 * np.linalg.norm(toward_center)
    assert printed_sign == pytest.approx(np.exp(np.log(EPS) * distance**2 / 0.5**2))
    assert printed_sign < 0.5
    # Swapped value cells: the vertical velocity does not enter the horizontal term and vice versa.
    b = reward(com_velocity=np.array([0.0, 0.0, 0.7]))
    assert b.kernels["horizontal_com_velocity"] == pytest.approx(1.0)
    assert b.kernels["vertical_com_velocity"] == pytest.approx(np.exp(np.log(EPS) * 0.49))


def test_com_projection_with_the_2_5_cm_margin():
    # The SP spans x in [-0.05, 0.11]: 2 cm from the toe edge is outside the shrunk polygon, 3 cm inside.
    assert reward(com_position=np.array([0.09, 0.0, 0.54])).kernels["com_projection"] == 0.0
    assert reward(com_position=np.array([0.08, 0.0, 0.54])).kernels["com_projection"] == 1.0
    assert reward(com_position=np.array([0.5, 0.0, 0.54])).kernels["com_projection"] == 0.0


def test_single_support_deactivates_steady_state_terms():
    b = reward(contact_right=False, force_right=0.0, cop_right=np.full(3, np.nan))
    assert not b.double_support
    for name in ("postural", "com_projection", "horizontal_com_velocity", "feet_in_contact"):
        assert b.kernels[name] == 0.0 and b.weighted[name] == 0.0, name
    assert b.kernels["feet_cops"] == pytest.approx(0.5)  # the lifted foot has no CoP
    assert b.kernels["feet_contact_forces"] == pytest.approx(0.5 * (1 + EPS))
    assert b.kernels["joint_torques"] == 1.0  # regularizers stay active
    assert b.total == pytest.approx(5 + 2 + 2 + 1 + 8 * 0.5 * (1 + EPS) + 20 * 0.5 + 3)


def test_links_in_contact_costs_ten():
    b = reward(links_in_contact=True)
    assert b.weighted["links_in_contact"] == -10.0
    assert b.total == pytest.approx(55.0)


def test_reward_validation():
    with pytest.raises(ValueError, match="com_position must have shape"):
        rw.push_recovery_reward(ideal(com_position=np.zeros(2)), MASS)
    with pytest.raises(ValueError, match="finite"):
        rw.push_recovery_reward(ideal(action=np.full(23, np.nan)), MASS)
    with pytest.raises(ValueError, match="mass and gravity must be > 0"):
        rw.push_recovery_reward(ideal(), -1.0)
    with pytest.raises(TypeError, match="RewardMeasurements"):
        rw.push_recovery_reward({"action": 0}, MASS)
    with pytest.raises(ValueError, match="same shape"):
        rw.push_recovery_reward(ideal(joint_positions=np.zeros(22)), MASS)


def test_fast_hull_matches_lip_support_polygon():
    """Oracle: scipy's Qhull through adherent_lite.lip.SupportPolygon."""
    rng = np.random.default_rng(1)
    for _ in range(30):
        pts = rng.normal(size=(rng.integers(3, 16), 2)) * [0.1, 0.15]
        hull = rw.convex_hull_2d(pts)
        poly = lip.SupportPolygon(pts, margin=0.0)
        assert {tuple(np.round(v, 12)) for v in hull} == {tuple(np.round(v, 12)) for v in poly.vertices}
        com = rng.normal(size=2) * 0.1
        inside, center = rw.support_polygon_check(pts, com, margin=0.02)
        assert inside == bool(poly.depth(com) >= 0.02)
        np.testing.assert_allclose(center, poly.vertices.mean(axis=0))
    assert rw.support_polygon_check(np.zeros((0, 2)), [0, 0]) == (False, None)
    inside, center = rw.support_polygon_check([[0, 0], [1, 0], [2, 0]], [1, 0])  # collinear: no area
    assert not inside and np.allclose(center, [1, 0])


# --- Table 4.1 -----------------------------------------------------------------------------------
def test_observation_layout_and_normalization():
    assert ob.OBSERVATION_SIZE == 62
    sizes = {name: size for name, size, _, _ in ob.OBSERVATION_LAYOUT}
    assert sizes == {"joint_positions": 23, "joint_velocities": 23, "base_height": 1, "base_orientation": 2,
                     "contacts": 2, "cop_forces": 2, "feet_positions": 6, "com_velocity": 3}
    robot = icub()
    ctrl = robot.joint_indices("controlled")
    lo, hi = robot.lower_limits[ctrl], robot.upper_limits[ctrl]
    rng = np.random.default_rng(0)
    s = rng.uniform(lo, hi)
    sd = rng.uniform(-2, 2, 23)
    feet = np.array([[0.1, 0.07, -0.6], [0.1, -0.07, -0.6]])
    o = ob.normalize_observation(s, sd, 0.6, [0.3, -0.2], [1, 0], [100.0, 0.0], feet, [0.3, 0.0, 0.4], lo, hi)
    sl = ob.OBSERVATION_SLICES
    np.testing.assert_allclose(o[sl["joint_positions"]], 2 * (s - lo) / (hi - lo) - 1)
    np.testing.assert_allclose(o[sl["joint_velocities"]], sd / np.pi)
    assert o[sl["base_height"]][0] == pytest.approx(2 * 0.6 / 0.78 - 1)
    np.testing.assert_allclose(o[sl["base_orientation"]], np.array([0.3, -0.2]) / (2 * np.pi))
    np.testing.assert_array_equal(o[sl["contacts"]], [1.0, 0.0])
    np.testing.assert_allclose(o[sl["cop_forces"]], [2 * 100 / 330 - 1, -1.0])
    np.testing.assert_allclose(o[sl["feet_positions"]], feet.ravel() / 0.78)
    np.testing.assert_allclose(o[sl["com_velocity"]], [0.1, 0.0, 0.4 / 3])
    # Out-of-range values saturate inside the Box (scalars clipped, vectors shortened to unit norm).
    o = ob.normalize_observation(hi + 1, np.full(23, 10.0), 2.0, [7.0, -7.0], [1, 1], [900.0, -5.0],
                                 feet * 3, [9.0, 0.0, 0.0], lo, hi)
    low, high = ob.observation_bounds()
    assert np.all((o >= low) & (o <= high))
    assert np.linalg.norm(o[sl["feet_positions"]][:3]) == pytest.approx(1.0)
    np.testing.assert_allclose(o[sl["com_velocity"]], [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="feet_positions must have shape"):
        ob.normalize_observation(s, sd, 0.6, [0, 0], [1, 1], [0, 0], np.zeros(6), np.zeros(3), lo, hi)
    with pytest.raises(ValueError, match="upper_limits must be strictly greater"):
        ob.normalize_observation(s, sd, 0.6, [0, 0], [1, 1], [0, 0], feet, np.zeros(3), hi, lo)
    assert [row["indices"] for row in ob.observation_table()][:3] == ["0-22", "23-45", "46-46"]
