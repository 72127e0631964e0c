"""Tests of adherent_lite.lip (thesis §1.3) against independent oracles.

Oracles: scipy.linalg.expm and solve_ivp for the LIP, centres of pressure of discrete point forces
for the ZMP, the total wrench (rigid.force_transform) for the global ZMP, matplotlib's Path and
brute-force edge distances for the support polygon, analytic CoM trajectories for the DCM/VRP.
"""

import numpy as np
import pytest
from matplotlib.path import Path
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from adherent_lite import lip
from adherent_lite.rigid import force_transform, transform

G = lip.GRAVITY


def rot_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --- LIP ---------------------------------------------------------------------------------------
def test_omega_and_bad_heights():
    assert lip.omega_from_height(0.53) == pytest.approx(np.sqrt(9.81 / 0.53))
    for bad in (0.0, -0.5, np.nan, np.inf):
        with pytest.raises(ValueError, match="com_height"):
            lip.omega_from_height(bad)
    with pytest.raises(TypeError, match="com_height"):
        lip.omega_from_height("tall")


def test_state_space_matches_lip_equation_and_is_unstable():
    w = 3.7
    A, B = lip.lip_state_space(w)
    x, v, p = 0.3, -0.2, 0.1
    assert np.allclose(A @ [x, v] + B * p, [v, w**2 * (x - p)])  # Eq. (1.3.5)
    assert np.allclose(sorted(np.linalg.eigvals(A).real), [-w, w])


def test_exact_discretization_matches_expm():
    rng = np.random.default_rng(0)
    for _ in range(5):
        w, dt = rng.uniform(1.0, 6.0), rng.uniform(1e-3, 0.2)
        A, B = lip.lip_state_space(w)
        aug = np.zeros((3, 3))
        aug[:2, :2], aug[:2, 2] = A, B
        E = expm(aug * dt)
        Ad, Bd = lip.lip_discrete(w, dt)
        assert np.allclose(Ad, E[:2, :2], atol=1e-12)
        assert np.allclose(Bd, E[:2, 2], atol=1e-12)


def test_lip_step_matches_solve_ivp_and_discrete_matrices():
    w, dt = lip.omega_from_height(0.53), 0.37
    x0, v0, p = np.array([0.02, -0.01]), np.array([0.1, 0.05]), np.array([0.05, 0.0])
    sol = solve_ivp(lambda t, s: np.concatenate([s[2:], w**2 * (s[:2] - p)]), (0, dt),
                    np.concatenate([x0, v0]), rtol=1e-12, atol=1e-14)
    x1, v1 = lip.lip_step(x0, v0, p, w, dt)
    assert np.allclose(np.concatenate([x1, v1]), sol.y[:, -1], atol=1e-10)
    Ad, Bd = lip.lip_discrete(w, dt)
    for axis in range(2):
        assert np.allclose(Ad @ [x0[axis], v0[axis]] + Bd * p[axis], [x1[axis], v1[axis]], atol=1e-13)


def test_lip_solution_batches_and_rejects_bad_input():
    x, v = lip.lip_solution(np.zeros((4, 2)), np.ones((4, 2)), [0.0, 0.0], 2.0, np.linspace(0, 1, 7))
    assert x.shape == v.shape == (7, 4, 2)
    assert np.allclose(x[0], 0.0) and np.allclose(v[0], 1.0)
    with pytest.raises(ValueError, match="t must be >= 0"):
        lip.lip_solution([0, 0], [0, 0], [0, 0], 2.0, -0.1)
    with pytest.raises(ValueError, match="com must have shape"):
        lip.lip_solution([0, 0, 0], [0, 0], [0, 0], 2.0, 0.1)
    with pytest.raises(ValueError, match="zmp must be finite"):
        lip.lip_step([0, 0], [0, 0], [np.nan, 0], 2.0, 0.1)
    with pytest.raises(ValueError, match="dt"):
        lip.lip_step([0, 0], [0, 0], [0, 0], 2.0, 0.0)


def test_contact_force_corrected_signs():
    """Erratum Eq. (1.3.2c)/hypothesis 3: f_z = +m|g| keeps the CoM height constant."""
    m, com, contact = 33.0, np.array([0.05, -0.02, 0.53]), np.array([0.01, 0.01, 0.0])
    f = lip.lip_contact_force(com, contact, m)
    acc = f / m + lip.GRAVITY_VECTOR  # Eq. (1.3.1a)
    w = lip.omega_from_height(com[2] - contact[2])
    assert f[2] == pytest.approx(m * G)
    assert np.allclose(acc, [w**2 * (com[0] - contact[0]), w**2 * (com[1] - contact[1]), 0.0])  # Eq. (1.3.3)
    assert np.allclose(np.cross(contact - com, f), 0.0, atol=1e-12)  # Eq. (1.3.1b)
    printed = f.copy()
    printed[2] = -m * G
    assert (printed / m + lip.GRAVITY_VECTOR)[2] == pytest.approx(-2 * G)  # the printed sign drops the CoM at 2g
    with pytest.raises(ValueError, match="above the contact"):
        lip.lip_contact_force([0, 0, -0.1], [0, 0, 0], m)


# --- ZMP ---------------------------------------------------------------------------------------
def point_forces(rng, n, z=0.0):
    pts = np.column_stack([rng.uniform(-0.05, 0.1, n), rng.uniform(-0.03, 0.04, n), np.full(n, z)])
    forces = np.column_stack([rng.normal(0, 2, n), rng.normal(0, 2, n), rng.uniform(1, 20, n)])
    return pts, forces


def wrench_about_origin(pts, forces):
    return np.concatenate([forces.sum(0), np.cross(pts, forces).sum(0)])


def test_local_zmp_is_centre_of_pressure():
    rng = np.random.default_rng(1)
    for h in (0.0, -0.0105):
        pts, forces = point_forces(rng, 30, z=h)
        cop = (pts[:, :2] * forces[:, 2:]).sum(0) / forces[:, 2].sum()
        assert np.allclose(lip.zmp_local(wrench_about_origin(pts, forces), plane_height=h), cop, atol=1e-12)
    # Eq. (1.3.11) as printed: plane z = 0
    assert np.allclose(lip.zmp_local([0, 0, 10.0, 0.2, -0.5, 0.0]), [0.05, 0.02])


def test_local_zmp_rejects_bad_wrenches():
    with pytest.raises(ValueError, match="f_z must be >"):
        lip.zmp_local([0, 0, -5.0, 0, 0, 0])
    with pytest.raises(ValueError, match="wrench must have shape"):
        lip.zmp_local([0, 0, 5.0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        lip.zmp_local([0, 0, np.nan, 0, 0, 0])


def two_feet(rng, height=0.0):
    Hs, wrenches, all_pts, all_f = [], [], [], []
    for pos, yaw in (((0.1, 0.08), 0.3), ((-0.05, -0.09), -0.2)):
        H = transform(rot_z(yaw), [pos[0], pos[1], height])
        pts, forces = point_forces(rng, 20)
        wrenches.append(wrench_about_origin(pts, forces))  # in the foot frame
        Hs.append(H)
        all_pts.append(pts @ H[:3, :3].T + H[:3, 3])
        all_f.append(forces @ H[:3, :3].T)
    return np.array(wrenches), np.array(Hs), np.vstack(all_pts), np.vstack(all_f)


def test_global_zmp_matches_total_wrench_and_centre_of_pressure():
    rng = np.random.default_rng(2)
    for height in (0.0, 0.2):
        W, H, pts, forces = two_feet(rng, height)
        zmp = lip.zmp_global(W, H)
        total = sum(force_transform(H[k]) @ W[k] for k in range(2))  # ᴵf = Σ ₐX^{L_k} f_k
        assert np.allclose(zmp, lip.zmp_local(total, plane_height=height), atol=1e-12)
        cop = (pts[:, :2] * forces[:, 2:]).sum(0) / forces[:, 2].sum()
        assert np.allclose(zmp, cop, atol=1e-12)


def test_global_zmp_of_one_contact_is_its_local_zmp_mapped():
    rng = np.random.default_rng(3)
    W, H, _, _ = two_feet(rng)
    local = lip.zmp_local(W[0])
    assert np.allclose(lip.zmp_global(W[:1], H[:1]), (H[0] @ [*local, 0.0, 1.0])[:2])
    unloaded = W.copy()
    unloaded[1] = 0.0  # a foot in the air carries no wrench and drops out
    assert np.allclose(lip.zmp_global(unloaded, H), lip.zmp_global(W[:1], H[:1]))


def test_global_zmp_rejects_non_coplanar_and_bad_input():
    rng = np.random.default_rng(4)
    W, H, _, _ = two_feet(rng)
    tilted = H.copy()
    tilted[0, :3, :3] = np.array([[1, 0, 0], [0, np.cos(0.2), -np.sin(0.2)], [0, np.sin(0.2), np.cos(0.2)]])
    with pytest.raises(ValueError, match="z axis vertical"):
        lip.zmp_global(W, tilted)
    raised = H.copy()
    raised[1, 2, 3] = 0.05
    with pytest.raises(ValueError, match="coplanar"):
        lip.zmp_global(W, raised)
    pulling = W.copy()
    pulling[0, 2] = -1.0
    with pytest.raises(ValueError, match=">= 0"):
        lip.zmp_global(pulling, H)
    with pytest.raises(ValueError, match="one per wrench"):
        lip.zmp_global(W, H[:1])
    bad = H.copy()
    bad[0, :3, :3] *= 2
    with pytest.raises(ValueError, match="rotation matrix"):
        lip.zmp_global(W, bad)


# --- support polygon ---------------------------------------------------------------------------
RECT = np.array([[0.1065, 0.041], [-0.0535, 0.041], [-0.0535, -0.031], [0.1065, -0.031]])


def feet_polygon(margin=0.0):
    left = lip.place_points(RECT, (0.05, 0.08), 0.2)
    right = lip.place_points(RECT * [1, -1], (-0.1, -0.08), -0.1)
    return lip.SupportPolygon([left, right], margin=margin), np.vstack([left, right])


def test_support_polygon_contains_matches_matplotlib_path():
    poly, _ = feet_polygon()
    rng = np.random.default_rng(5)
    pts = rng.uniform([-0.25, -0.2], [0.25, 0.2], size=(4000, 2))
    inside = Path(poly.vertices).contains_points(pts)
    d = poly.depth(pts)
    clear = np.abs(d) > 1e-9
    assert np.array_equal(poly.contains(pts)[clear], inside[clear])
    assert inside.sum() > 500 and (~inside).sum() > 500


def test_support_polygon_depth_is_distance_to_boundary_inside():
    poly, _ = feet_polygon()
    rng = np.random.default_rng(6)
    pts = rng.uniform([-0.2, -0.15], [0.2, 0.15], size=(2000, 2))
    pts = pts[poly.depth(pts) > 0]
    V = np.vstack([poly.vertices, poly.vertices[:1]])
    a, b = V[:-1], V[1:]
    ab = b - a
    s = np.clip(np.einsum("nkd,kd->nk", pts[:, None] - a, ab) / np.einsum("kd,kd->k", ab, ab), 0, 1)
    closest = a + s[..., None] * ab
    brute = np.min(np.linalg.norm(pts[:, None] - closest, axis=-1), axis=1)
    assert np.allclose(poly.depth(pts), brute, atol=1e-12)


def test_support_polygon_margin_and_shrunk_vertices():
    poly, _ = feet_polygon(margin=0.01)
    assert np.allclose(poly.depth(poly.shrunk_vertices()), 0.01, atol=1e-12)
    assert poly.contains(poly.vertices.mean(0)) and not poly.contains(poly.vertices[0])
    assert poly.contains(poly.vertices).tolist() == [False] * len(poly.vertices)
    single = lip.SupportPolygon(RECT, margin=0.02)
    assert single.contains([0.0, 0.0]) and not single.contains([0.0, 0.03])
    with pytest.raises(ValueError, match="leaves no room"):
        lip.SupportPolygon(RECT, margin=0.05)
    with pytest.raises(ValueError, match="margin must be >= 0"):
        lip.SupportPolygon(RECT, margin=-0.01)
    with pytest.raises(ValueError, match="2D region"):
        lip.SupportPolygon([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValueError, match=r"shape \(K, 2\)"):
        lip.SupportPolygon(np.zeros(5))


def test_inradius_and_shrunk_polygon_of_random_hulls():
    assert lip.SupportPolygon(RECT).inradius == pytest.approx(0.036)
    lip.SupportPolygon(RECT, margin=0.0359)
    with pytest.raises(ValueError, match="leaves no room"):
        lip.SupportPolygon(RECT, margin=0.0361)
    rng = np.random.default_rng(7)
    for _ in range(5):
        poly = lip.SupportPolygon(rng.normal(size=(12, 2)))
        poly = lip.SupportPolygon(poly.vertices, margin=0.7 * poly.inradius)  # short edges vanish at this margin
        inner = poly.shrunk_vertices()
        assert np.allclose(poly.depth(inner), poly.margin, atol=1e-9)
        pts = rng.uniform(poly.vertices.min(0), poly.vertices.max(0), size=(3000, 2))
        d = poly.depth(pts)
        clear = np.abs(d - poly.margin) > 1e-9
        assert np.array_equal(Path(inner).contains_points(pts)[clear], (d >= poly.margin)[clear])


def test_place_points_rotates_then_translates():
    out = lip.place_points(RECT, (1.0, 2.0), np.pi / 3)
    assert np.allclose(out, RECT @ rot_z(np.pi / 3)[:2, :2].T + [1.0, 2.0])
    assert np.allclose(lip.place_points(np.column_stack([RECT, np.ones(4)]), (0, 0), 0.0), RECT)
    with pytest.raises(ValueError, match="position"):
        lip.place_points(RECT, (0, 0, 0), 0.0)


# --- DCM, eCMP, VRP ----------------------------------------------------------------------------
def com_traj(t):
    """An arbitrary smooth 3D CoM trajectory and its first two derivatives."""
    a, f = np.array([0.05, 0.03, 0.02]), np.array([1.3, 0.7, 2.1])
    x = np.array([0.1, 0.0, 0.5]) + a * np.sin(f * t)
    return x, a * f * np.cos(f * t), -a * f**2 * np.sin(f * t)


def test_vrp_with_corrected_sign_gives_dcm_dynamics():
    """Eqs. (1.3.16)–(1.3.23) for a general (non-LIP) motion; erratum Eq. (1.3.22)."""
    m, b = 33.0, 0.2
    for t in np.linspace(0, 3, 7):
        x, xd, xdd = com_traj(t)
        force = m * xdd - m * lip.GRAVITY_VECTOR  # Eq. (1.3.15)
        xi = lip.dcm(x, xd, 1.0 / b)
        xi_dot = xd + b * xdd  # Eq. (1.3.18a)
        e = lip.ecmp(x, force, m, b)
        assert np.allclose(force, m / b**2 * (x - e))  # Eq. (1.3.19), α = m/b²
        r = lip.vrp(e, b)
        assert np.allclose(xi_dot, (xi - r) / b, atol=1e-12)  # Eq. (1.3.23)
        assert r[2] - e[2] == pytest.approx(b**2 * G)  # VRP above the eCMP
        printed = e + b**2 * lip.GRAVITY_VECTOR  # Eq. (1.3.22) as printed
        assert not np.allclose(xi_dot, (xi - printed) / b, atol=1e-3)


def test_planar_dcm_com_dynamics_on_lip_solution():
    w, p = lip.omega_from_height(0.6), np.array([0.02, -0.01])
    t = np.linspace(0, 0.5, 2001)
    x, v = lip.lip_solution([0.05, 0.0], [0.0, 0.1], p, w, t)
    xi = lip.dcm(x, v, w)
    xi_dot_num = np.gradient(xi, t, axis=0)
    xi_dot = np.array([lip.dcm_velocity(xi[k], p, w) for k in range(len(t))])
    assert np.allclose(xi_dot_num[2:-2], xi_dot[2:-2], rtol=1e-5, atol=1e-7)  # Eq. (1.3.25)
    assert np.allclose(lip.com_velocity(x[100], xi[100], w), v[100])  # Eq. (1.3.26)
    assert np.allclose(lip.zmp_from_dcm(xi[100], xi_dot[100], w), p)
    with pytest.raises(ValueError, match="same size"):
        lip.dcm([0.0, 0.0], [0.0, 0.0, 0.0], w)
