"""Tests of adherent_lite.rigid (thesis §1.1) against pinocchio, scipy's expm, finite differences
and closed forms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

from adherent_lite import rigid

SEEDS = range(40)
REPS = rigid.REPRESENTATIONS


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return pin.exp3(rng.uniform(-np.pi, np.pi) * unit(rng))


def random_transform(rng: np.random.Generator) -> np.ndarray:
    return pin.SE3(random_rotation(rng), rng.normal(size=3) * 2.0).homogeneous


def unit(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def assert_close(actual, desired, atol, rtol=0.0):
    """assert_allclose with an absolute tolerance only (numpy's default rtol=1e-7 would hide errors)."""
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=atol)


def central_difference(fun, t: float, h: float = 1e-5) -> np.ndarray:
    return (fun(t + h) - fun(t - h)) / (2.0 * h)


# ----------------------------------------------------------------------------- hat / vee


@pytest.mark.parametrize("seed", SEEDS)
def test_hat_vee_against_pinocchio_and_cross_product(seed):
    rng = np.random.default_rng(seed)
    w, u, xi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6)
    assert_close(rigid.hat(w), pin.skew(w), atol=0)
    assert_close(rigid.hat(w) @ u, np.cross(w, u), atol=1e-14)
    assert_close(rigid.vee(rigid.hat(w)), w, atol=0)
    X = rigid.hat(xi)
    assert_close(X[:3, :3], pin.skew(xi[3:]), atol=0)
    assert_close(X[:3, 3], xi[:3], atol=0)
    assert_close(X[3], 0.0, atol=0)
    assert_close(rigid.vee(X), xi, atol=0)


# ----------------------------------------------------------------------------- exp / log


@pytest.mark.parametrize("seed", SEEDS)
def test_exp_log_so3_against_pinocchio(seed):
    rng = np.random.default_rng(seed)
    w = unit(rng) * rng.uniform(0.0, 3.0)  # |w| < pi: log recovers w
    R = rigid.exp_so3(w)
    assert_close(R, pin.exp3(w), atol=1e-14)
    assert_close(R, expm(pin.skew(w)), atol=1e-13)
    assert_close(rigid.log_so3(R), pin.log3(R), atol=1e-9)
    assert_close(rigid.log_so3(R), w, atol=1e-13)
    # a rotation vector longer than pi wraps to an equivalent one of norm <= pi
    w_long = unit(rng) * rng.uniform(np.pi, 3 * np.pi)
    R_long = rigid.exp_so3(w_long)
    w_wrapped = rigid.log_so3(R_long)
    assert np.linalg.norm(w_wrapped) <= np.pi + 1e-12
    assert_close(rigid.exp_so3(w_wrapped), R_long, atol=1e-13)


@pytest.mark.parametrize("seed", SEEDS)
def test_exp_log_se3_against_pinocchio_and_expm(seed):
    rng = np.random.default_rng(seed)
    xi = np.concatenate([rng.normal(size=3) * 2.0, unit(rng) * rng.uniform(0.0, 3.0)])
    H = rigid.exp_se3(xi)
    assert_close(H, pin.exp6(xi).homogeneous, atol=1e-13)
    assert_close(H, expm(rigid.hat(xi)), atol=1e-12)
    assert_close(rigid.log_se3(H), pin.log6(H).vector, atol=1e-9)
    assert_close(rigid.log_se3(H), xi, atol=1e-12)
    H_rand = random_transform(rng)
    assert_close(rigid.exp_se3(rigid.log_se3(H_rand)), H_rand, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-4, 9.99e-3, 1e-2, 1.001e-2, 0.1])
def test_exp_log_near_zero_angle(angle):
    rng = np.random.default_rng(7)
    for _ in range(5):
        w = unit(rng) * angle
        R = rigid.exp_so3(w)
        assert_close(R, pin.exp3(w), atol=1e-15)
        assert_close(rigid.log_so3(R), w, atol=1e-15, rtol=1e-10)
        xi = np.concatenate([rng.normal(size=3), w])
        H = rigid.exp_se3(xi)
        assert_close(H, pin.exp6(xi).homogeneous, atol=1e-14)
        assert_close(H, expm(rigid.hat(xi)), atol=1e-14)
        assert_close(rigid.log_se3(H), xi, atol=1e-14)


@pytest.mark.parametrize("gap", [0.0, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 0.5, np.pi / 3 + 1e-9])
def test_exp_log_near_pi(gap):
    """Angles pi - gap: the axis must be recovered from the symmetric part (s = sin(theta) a ~ 0)."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        a = unit(rng)
        w = a * (np.pi - gap)
        R = rigid.exp_so3(w)
        w_log = rigid.log_so3(R)
        assert np.linalg.norm(w_log) <= np.pi + 1e-12
        assert_close(rigid.exp_so3(w_log), R, atol=1e-14)
        if gap > 1e-10:  # below that, w and -w are the same rotation to machine precision
            assert_close(w_log, w, atol=1e-13)
        else:
            assert min(np.abs(w_log - w).max(), np.abs(w_log + w).max()) < 1e-7
        xi = np.concatenate([rng.normal(size=3), w])
        H = rigid.exp_se3(xi)
        assert_close(rigid.exp_se3(rigid.log_se3(H)), H, atol=1e-13)
        if gap > 1e-10:
            assert_close(rigid.log_se3(H), xi, atol=1e-12)


def test_log_so3_exactly_pi_about_coordinate_axes():
    for axis in np.eye(3):
        R = 2.0 * np.outer(axis, axis) - np.eye(3)  # rotation by pi
        w = rigid.log_so3(R)
        assert np.isclose(np.linalg.norm(w), np.pi, atol=1e-15)
        assert_close(np.abs(w), np.pi * axis, atol=1e-15)
        assert_close(rigid.exp_so3(w), R, atol=1e-15)


def test_log_so3_slightly_non_orthogonal_input_within_tolerance():
    rng = np.random.default_rng(3)
    w = unit(rng) * 1.2
    R = rigid.exp_so3(w) + 1e-8 * rng.normal(size=(3, 3))
    assert_close(rigid.log_so3(R), w, atol=1e-7)


# ----------------------------------------------------------------------------- Rodrigues (Eq. 1.2.5)


@pytest.mark.parametrize("seed", SEEDS)
def test_rodrigues_matches_exp_so3_and_pinocchio(seed):
    rng = np.random.default_rng(seed)
    a, s = unit(rng), rng.uniform(-2 * np.pi, 2 * np.pi)
    R = rigid.rodrigues(a, s)
    assert_close(R, rigid.exp_so3(s * a), atol=1e-14)
    assert_close(R, pin.exp3(s * a), atol=1e-14)
    assert_close(R @ a, a, atol=1e-14)  # the axis is fixed
    rigid.as_rotation(R, tol=1e-12)


def test_printed_rodrigues_form_is_wrong():
    """Erratum Eq. (1.2.5): I + cos(s) a^ + sin(s) (a^)^2 is not the joint rotation.

    Closed forms: M^T M - I = (2 sin s - 1) (a^)^2 and det M = 2 (1 - sin s), so M is orthogonal
    only where sin s = 1/2, and even there it rotates by the wrong angle.
    """
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, s = unit(rng), rng.uniform(-np.pi, np.pi)
        A = rigid.hat(a)
        printed = np.eye(3) + np.cos(s) * A + np.sin(s) * (A @ A)
        assert_close(printed.T @ printed - np.eye(3), (2 * np.sin(s) - 1) * (A @ A), atol=1e-14)
        assert np.isclose(np.linalg.det(printed), 2 * (1 - np.sin(s)), atol=1e-13)
        if abs(np.sin(s) - 0.5) > 1e-3:
            with pytest.raises(ValueError, match="rotation matrix"):
                rigid.as_rotation(printed)
    a = unit(rng)
    A = rigid.hat(a)
    assert np.abs(np.eye(3) + A - np.eye(3)).max() > 0.1  # s = 0: printed form is I + a^, not I
    s = np.pi / 6  # orthogonal here, but a rotation by pi/3 instead of pi/6
    printed = np.eye(3) + np.cos(s) * A + np.sin(s) * (A @ A)
    assert_close(printed, rigid.rodrigues(a, np.pi / 3), atol=1e-14)
    assert np.abs(printed - rigid.rodrigues(a, s)).max() > 0.1


# ----------------------------------------------------------------------------- transforms & adjoint


@pytest.mark.parametrize("seed", SEEDS)
def test_transforms_against_pinocchio(seed):
    rng = np.random.default_rng(seed)
    R, p = random_rotation(rng), rng.normal(size=3)
    M = pin.SE3(R, p)
    H = rigid.transform(R, p)
    assert_close(H, M.homogeneous, atol=0)
    assert_close(rigid.inverse_transform(H), M.inverse().homogeneous, atol=1e-14)
    assert_close(rigid.inverse_transform(H) @ H, np.eye(4), atol=1e-14)
    assert_close(rigid.velocity_transform(H), M.action, atol=1e-14)
    assert_close(rigid.force_transform(H), M.dualAction, atol=1e-14)
    pts = rng.normal(size=(5, 3))
    assert_close(rigid.transform_points(H, pts), [M.act(q) for q in pts], atol=1e-14)
    assert_close(rigid.transform_points(H, pts[0]), (H @ np.append(pts[0], 1.0))[:3], atol=1e-14)
    Hm = rigid.mixed_frame_transform(H)
    assert_close(Hm, pin.SE3(R, np.zeros(3)).homogeneous, atol=0)
    # B[A] = (o_B, [A]): its pose in A is translation-only, and composing with Hm gives back H
    assert_close(rigid.transform(np.eye(3), p) @ Hm, H, atol=1e-14)


@pytest.mark.parametrize("seed", SEEDS)
def test_adjoint_is_change_of_frame(seed):
    """Eqs. (1.1.27)-(1.1.34): X v is conjugation in se(3), a group homomorphism, and force_transform
    is its inverse transpose (Eq. 1.1.40 erratum)."""
    rng = np.random.default_rng(seed)
    H1, H2, v = random_transform(rng), random_transform(rng), rng.normal(size=6)
    X1 = rigid.velocity_transform(H1)
    assert_close(rigid.hat(X1 @ v), H1 @ rigid.hat(v) @ rigid.inverse_transform(H1), atol=1e-13)
    assert_close(rigid.velocity_transform(H1 @ H2), X1 @ rigid.velocity_transform(H2), atol=1e-13)
    assert_close(rigid.velocity_transform(rigid.inverse_transform(H1)), np.linalg.inv(X1), atol=1e-12)
    assert_close(rigid.force_transform(H1), np.linalg.inv(X1).T, atol=1e-12)
    assert_close(
        rigid.force_transform(H1), rigid.velocity_transform(rigid.inverse_transform(H1)).T, atol=1e-13
    )
    R, a = H1[:3, :3], rng.normal(size=3)
    assert_close(R @ rigid.hat(a) @ R.T, rigid.hat(R @ a), atol=1e-14)  # Eq. (1.1.30)


@pytest.mark.parametrize("seed", SEEDS)
def test_power_invariance_and_transpose_erratum(seed):
    rng = np.random.default_rng(seed)
    H, v, f = random_transform(rng), rng.normal(size=6), rng.normal(size=6)
    X, Xf = rigid.velocity_transform(H), rigid.force_transform(H)
    assert np.isclose((X @ v) @ (Xf @ f), v @ f, atol=1e-12)
    # the label of Eq. (1.1.40), X^T, does not preserve power for a generic transform
    assert abs((X @ v) @ (X.T @ f) - v @ f) > 1e-6
    assert np.abs(X.T - Xf).max() > 1e-3
    for a in REPS:
        for b in REPS:
            assert np.isclose(
                rigid.convert_velocity(H, v, a, b) @ rigid.convert_wrench(H, f, a, b), v @ f, atol=1e-12
            )


# ----------------------------------------------------------------------------- representations


@pytest.mark.parametrize("seed", SEEDS)
def test_representation_conversions_against_pinocchio(seed):
    rng = np.random.default_rng(seed)
    R, p = random_rotation(rng), rng.normal(size=3)
    H, M, Mm = rigid.transform(R, p), pin.SE3(R, p), pin.SE3(R, np.zeros(3))
    v, f = rng.normal(size=6), rng.normal(size=6)
    assert_close(rigid.convert_velocity(H, v, "left", "right"), M.act(pin.Motion(v)).vector, atol=1e-13)
    assert_close(rigid.convert_velocity(H, v, "left", "mixed"), Mm.act(pin.Motion(v)).vector, atol=1e-13)
    assert_close(rigid.convert_wrench(H, f, "left", "right"), M.act(pin.Force(f)).vector, atol=1e-13)
    assert_close(rigid.convert_wrench(H, f, "left", "mixed"), Mm.act(pin.Force(f)).vector, atol=1e-13)
    # Eq. (1.1.41): the mixed wrench is blockdiag(R, R) times the body wrench
    assert_close(rigid.convert_wrench(H, f, "left", "mixed"), np.r_[R @ f[:3], R @ f[3:]], atol=1e-14)
    # Eq. (1.1.26) in matrix form: mixed -> right adds o x omega to the linear part
    T = rigid.velocity_representation_transform(H, "mixed", "right")
    assert_close(T, np.block([[np.eye(3), pin.skew(p)], [np.zeros((3, 3)), np.eye(3)]]), atol=0)
    assert_close(rigid.velocity_representation_transform(H, "left", "right"), M.action, atol=1e-14)
    for a in REPS:
        assert_close(rigid.velocity_representation_transform(H, a, a), np.eye(6), atol=1e-14)
        for b in REPS:
            Tab = rigid.velocity_representation_transform(H, a, b)
            assert_close(Tab @ rigid.velocity_representation_transform(H, b, a), np.eye(6), atol=1e-12)
            assert_close(rigid.wrench_representation_transform(H, a, b), np.linalg.inv(Tab).T, atol=1e-12)
            for c in REPS:  # transitivity
                assert_close(
                    rigid.convert_velocity(H, rigid.convert_velocity(H, v, a, b), b, c),
                    rigid.convert_velocity(H, v, a, c),
                    atol=1e-12,
                )


def _free_flyer():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    return model, model.createData()


@pytest.mark.parametrize("seed", range(10))
def test_trivializations_against_pinocchio_free_flyer(seed):
    """pinocchio's LOCAL / WORLD / LOCAL_WORLD_ALIGNED velocities of a free-flyer body are our
    left / right / mixed velocities; H_dot comes from central differences of pin.integrate."""
    rng = np.random.default_rng(seed)
    model, data = _free_flyer()
    q = np.concatenate([rng.normal(size=3), pin.Quaternion(random_rotation(rng)).coeffs()])
    nu = rng.normal(size=6)

    def pose(t):
        pin.forwardKinematics(model, data, pin.integrate(model, q, nu * t))
        return data.oMi[1].homogeneous.copy()

    H, H_dot = pose(0.0), central_difference(pose, 0.0)
    pin.forwardKinematics(model, data, q, nu)
    ours = {
        "left": rigid.left_trivialized_velocity(H, H_dot),
        "right": rigid.right_trivialized_velocity(H, H_dot),
        "mixed": rigid.mixed_velocity(H, H_dot),
    }
    peer = {"left": pin.LOCAL, "right": pin.WORLD, "mixed": pin.LOCAL_WORLD_ALIGNED}
    for name, frame in peer.items():
        assert_close(ours[name], pin.getVelocity(model, data, 1, frame).vector, atol=1e-8)


def generic_trajectory(t: float) -> np.ndarray:
    """A smooth pose with non-constant linear and angular velocity."""
    w = np.array([0.3 + 0.8 * t, -0.5 * t**2, 1.1 * np.sin(t)])
    p = np.array([1.0 + np.cos(2 * t), 0.5 * t**3, -0.3 + np.sin(t)])
    return rigid.transform(pin.exp3(w), p)


def generic_position_rate(t: float) -> np.ndarray:
    return np.array([-2 * np.sin(2 * t), 1.5 * t**2, np.cos(t)])


@pytest.mark.parametrize("t", np.linspace(-1.5, 1.5, 9))
def test_trivializations_against_finite_differences(t):
    H, H_dot = generic_trajectory(t), central_difference(generic_trajectory, t)
    v_left = rigid.left_trivialized_velocity(H, H_dot)
    v_right = rigid.right_trivialized_velocity(H, H_dot)
    v_mixed = rigid.mixed_velocity(H, H_dot)
    R, o = H[:3, :3], H[:3, 3]
    # mixed linear part is d/dt of the position (analytic), Eq. (1.1.37)
    assert_close(v_mixed[:3], generic_position_rate(t), atol=1e-8)
    # angular parts from relative rotations over +-h (pinocchio log3), Eqs. (1.1.15)-(1.1.16)
    h = 1e-5
    Rp, Rm = generic_trajectory(t + h)[:3, :3], generic_trajectory(t - h)[:3, :3]
    assert_close(v_left[3:], (pin.log3(R.T @ Rp) - pin.log3(R.T @ Rm)) / (2 * h), atol=1e-8)
    assert_close(v_right[3:], (pin.log3(Rp @ R.T) - pin.log3(Rm @ R.T)) / (2 * h), atol=1e-8)
    assert_close(v_mixed[3:], v_right[3:], atol=1e-9)
    assert_close(v_left[:3], R.T @ generic_position_rate(t), atol=1e-8)  # Eq. (1.1.19)
    assert_close(v_right[:3], generic_position_rate(t) + np.cross(o, v_right[3:]), atol=1e-8)  # (1.1.26)
    # the adjoint relations, Eqs. (1.1.28) and (1.1.37)
    assert_close(v_right, rigid.velocity_transform(H) @ v_left, atol=1e-9)
    assert_close(v_mixed, rigid.velocity_transform(rigid.mixed_frame_transform(H)) @ v_left, atol=1e-9)
    for name, v in {"left": v_left, "right": v_right, "mixed": v_mixed}.items():
        assert_close(rigid.transform_derivative(H, v, name), H_dot, atol=1e-9)
        for other, w in {"left": v_left, "right": v_right, "mixed": v_mixed}.items():
            assert_close(rigid.convert_velocity(H, v, name, other), w, atol=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_constant_twist_motions(seed):
    """exp(t xi) H0 has constant right-trivialized velocity xi; H0 exp(t xi) constant left one."""
    rng = np.random.default_rng(seed)
    xi, H0 = rng.normal(size=6), random_transform(rng)
    for t in (0.0, 0.7, -1.3):
        H = rigid.exp_se3(t * xi) @ H0
        H_dot = central_difference(lambda s: rigid.exp_se3(s * xi) @ H0, t)
        assert_close(rigid.right_trivialized_velocity(H, H_dot), xi, atol=1e-8)
        H = H0 @ rigid.exp_se3(t * xi)
        H_dot = central_difference(lambda s: H0 @ rigid.exp_se3(s * xi), t)
        assert_close(rigid.left_trivialized_velocity(H, H_dot), xi, atol=1e-8)


@pytest.mark.parametrize("seed", range(10))
def test_point_velocity_against_finite_differences(seed):
    rng = np.random.default_rng(seed)
    xi, H0 = rng.normal(size=6), random_transform(rng)
    body_points = rng.normal(size=(4, 3))

    def H_of(t):
        return rigid.exp_se3(t * xi) @ H0

    H, H_dot = H_of(0.3), central_difference(H_of, 0.3)
    pts = rigid.transform_points(H, body_points)
    fd = central_difference(lambda t: rigid.transform_points(H_of(t), body_points), 0.3)
    assert_close(rigid.point_velocity(H, H_dot, pts), fd, atol=1e-8)
    # at the origin of A the field is the right-trivialized linear velocity; at o_B it is o_dot
    assert_close(rigid.point_velocity(H, H_dot, np.zeros(3)), rigid.right_trivialized_velocity(H, H_dot)[:3], atol=1e-9)
    assert_close(rigid.point_velocity(H, H_dot, H[:3, 3]), rigid.mixed_velocity(H, H_dot)[:3], atol=1e-9)


# ----------------------------------------------------------------------------- error paths


GOOD_R = pin.exp3(np.array([0.1, 0.2, 0.3]))
GOOD_H = pin.SE3(GOOD_R, np.array([1.0, 2.0, 3.0])).homogeneous
GOOD_H_DOT = rigid.transform_derivative(GOOD_H, np.arange(6.0), "left")
NAN33 = np.full((3, 3), np.nan)


@pytest.mark.parametrize(
    "fun, args, match",
    [
        (rigid.as_rotation, (np.eye(4),), r"R must have shape \(3, 3\)"),
        (rigid.as_rotation, (NAN33,), "R must be finite"),
        (rigid.as_rotation, (np.diag([1.0, -1.0, 1.0]),), r"got det = -1\.0$"),
        (rigid.as_rotation, (np.diag([1.0, 1.0, 1.1]),), r"max \|R\^T R - I\|"),
        (rigid.log_so3, (-np.eye(3),), "rotation matrix"),
        (rigid.log_so3, (2 * np.eye(3),), "rotation matrix"),
        (rigid.log_so3, (np.ones(3),), "shape"),
        (rigid.exp_so3, (np.ones(4),), r"omega must have shape \(3,\)"),
        (rigid.exp_so3, ([np.nan, 0, 0],), "omega must be finite"),
        (rigid.exp_se3, (np.ones(3),), r"xi must have shape \(6,\)"),
        (rigid.exp_se3, ([0, 0, 0, np.inf, 0, 0],), "xi must be finite"),
        (rigid.log_se3, (np.eye(3),), r"H must have shape \(4, 4\)"),
        (rigid.log_se3, (np.diag([1.0, 1.0, 1.0, 2.0]),), "last row"),
        (rigid.log_se3, (np.diag([1.0, 1.0, -1.0, 1.0]),), r"H\[:3, :3\] must be a rotation"),
        (rigid.inverse_transform, (np.full((4, 4), np.nan),), "H must be finite"),
        (rigid.velocity_transform, (np.diag([2.0, 1.0, 1.0, 1.0]),), "rotation"),
        (rigid.force_transform, (np.zeros((4, 4)),), "last row"),
        (rigid.mixed_frame_transform, (np.eye(3),), "shape"),
        (rigid.transform, (np.eye(3), [1.0, 2.0]), r"p must have shape \(3,\)"),
        (rigid.transform, (-np.eye(3), [1.0, 2.0, 3.0]), "rotation"),
        (rigid.transform_points, (GOOD_H, np.ones((3, 2))), r"points must have shape \(3,\) or \(N, 3\)"),
        (rigid.transform_points, (GOOD_H, [np.nan, 0, 0]), "points must be finite"),
        (rigid.rodrigues, ([1.0, 1.0, 0.0], 0.3), r"axis must be a unit vector.*got \|axis\| = 1\.41421"),
        (rigid.rodrigues, ([0.0, 0.0, 0.0], 0.3), r"got \|axis\| = 0"),
        (rigid.rodrigues, ([0.0, 0.0, 1.0], np.nan), "angle must be finite"),
        (rigid.rodrigues, ([0.0, 0.0, 1.0], [0.1, 0.2]), "angle must be a scalar"),
        (rigid.rodrigues, ([0.0, 1.0], 0.1), r"axis must have shape \(3,\)"),
        (rigid.hat, (np.ones(4),), "3-vector or a 6-vector"),
        (rigid.hat, ([np.nan, 0, 0],), "finite"),
        (rigid.vee, (np.ones((3, 3)),), "skew-symmetric"),
        (rigid.vee, (np.ones((4, 4)),), "last row is zero"),
        (rigid.vee, (np.zeros((2, 2)),), "3x3 or 4x4"),
        (rigid.convert_velocity, (GOOD_H, np.ones(6), "body", "mixed"), r"from_ must be one of 'left' \(body\)"),
        (rigid.convert_velocity, (GOOD_H, np.ones(6), "left", None), "to must be one of"),
        (rigid.convert_velocity, (GOOD_H, np.ones(5), "left", "right"), r"v must have shape \(6,\)"),
        (rigid.convert_wrench, (GOOD_H, np.ones(6), "left", "world"), "to must be one of"),
        (rigid.convert_wrench, (GOOD_H, [np.nan] * 6, "left", "right"), "f must be finite"),
        (rigid.velocity_representation_transform, (np.diag([-1.0, -1.0, -1.0, 1.0]), "left", "right"), "rotation"),
        (rigid.transform_derivative, (GOOD_H, np.ones(6), "inertial"), "representation must be one of"),
        (rigid.transform_derivative, (GOOD_H, np.ones(3), "left"), r"v must have shape \(6,\)"),
    ],
)
def test_bad_inputs_raise_clear_errors(fun, args, match):
    with pytest.raises(ValueError, match=match):
        fun(*args)


def test_non_numeric_inputs_raise_type_error():
    for fun, args in [
        (rigid.as_rotation, ("abc",)),
        (rigid.hat, ("abc",)),
        (rigid.vee, (object(),)),
        (rigid.exp_so3, ("xyz",)),
        (rigid.rodrigues, ([0.0, 0.0, 1.0], "a")),
        (rigid.transform_points, (GOOD_H, "p")),
    ]:
        with pytest.raises(TypeError):
            fun(*args)


SYMMETRIC = np.zeros((4, 4))
SYMMETRIC[:3, :3] = GOOD_R @ np.diag([1.0, 2.0, 3.0])  # R^T R_dot symmetric: not tangent to SE(3)
LAST_ROW = GOOD_H_DOT.copy()
LAST_ROW[3, 3] = 1.0
SLIGHTLY_OFF = GOOD_H_DOT.copy()
SLIGHTLY_OFF[:3, :3] += 1e-4 * GOOD_R


@pytest.mark.parametrize(
    "fun", [rigid.left_trivialized_velocity, rigid.right_trivialized_velocity, rigid.mixed_velocity, rigid.point_velocity]
)
@pytest.mark.parametrize(
    "H, H_dot, match",
    [
        (GOOD_H, SYMMETRIC, "H_dot must be tangent to SE"),
        (GOOD_H, SLIGHTLY_OFF, "H_dot must be tangent to SE"),
        (GOOD_H, LAST_ROW, "H_dot must have a zero last row"),
        (GOOD_H, np.zeros((3, 3)), r"H_dot must have shape \(4, 4\)"),
        (GOOD_H, np.full((4, 4), np.nan), "H_dot must be finite"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), GOOD_H_DOT, r"H\[:3, :3\] must be a rotation"),
        (np.eye(3), GOOD_H_DOT, r"H must have shape \(4, 4\)"),
        (np.diag([1.0, 1.0, 1.0, 0.0]), GOOD_H_DOT, "last row"),
    ],
)
def test_bad_H_dot_raises(fun, H, H_dot, match):
    args = (H, H_dot, np.zeros(3)) if fun is rigid.point_velocity else (H, H_dot)
    with pytest.raises(ValueError, match=match):
        fun(*args)


def test_H_dot_tolerance_is_adjustable():
    # a 1e-4 non-tangent perturbation passes with a looser tolerance, and the result is the skew part
    v = rigid.left_trivialized_velocity(GOOD_H, SLIGHTLY_OFF, tol=1e-3)
    assert_close(v, np.arange(6.0), atol=1e-3)
    rigid.as_transform_derivative(GOOD_H_DOT, GOOD_H)  # a true derivative passes the default


@pytest.mark.parametrize("axis, e", [("x", [1.0, 0, 0]), ("y", [0, 1.0, 0]), ("z", [0, 0, 1.0])])
def test_axis_rotation_matches_exp_so3_and_batches(axis, e):
    angles = np.random.default_rng(3).uniform(-4, 4, size=(5, 2))
    R = rigid.axis_rotation(axis, angles)
    assert R.shape == (5, 2, 3, 3)
    for idx in np.ndindex(angles.shape):
        np.testing.assert_allclose(R[idx], rigid.exp_so3(angles[idx] * np.array(e)), atol=1e-14)
    with pytest.raises(ValueError, match="axis must be"):
        rigid.axis_rotation("w", 0.0)
    with pytest.raises(ValueError, match="finite"):
        rigid.axis_rotation(axis, np.nan)
