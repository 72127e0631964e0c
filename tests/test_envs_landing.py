"""Initial DCM excursions of the standing test's episodes (adherent_lite.envs.landing)."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from adherent_lite.envs import PushRecoveryEnv, ZeroPolicy, evaluate_standing
from adherent_lite.envs.evaluation import trial_seeds
from adherent_lite.envs.landing import (LandingTable, initial_excursions, landing_table, landing_table_main,
                                        load_landing_table, save_landing_table, success_by_excursion)
from adherent_lite.kinematics.state import pinocchio_configuration, pinocchio_velocity
from adherent_lite.robots import icub


def _oracle(env):
    """CoM, its velocity and the sole corners from pinocchio directly; distances via scipy's hull."""
    robot = icub()
    model = robot.model
    data = model.createData()
    H, s, nu = env.sim.state()
    q, v = pinocchio_configuration(H, s), pinocchio_velocity(H, nu)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    com = pin.centerOfMass(model, data, q, v)
    vcom = np.array(data.vcom[0])
    corners = []
    for foot in ("left", "right"):
        r = robot.sole_rectangle(foot)
        M = data.oMf[model.getFrameId(r.frame)]
        corners += [(M.rotation @ c + M.translation)[:2] for c in r.corners()]
    hull = ConvexHull(np.array(corners))
    xi = com[:2] + vcom[:2] / np.sqrt(9.81 / com[2])

    def distance(p):  # scipy: outward normals, a.p + b <= 0 inside
        d = hull.equations[:, :2] @ p + hull.equations[:, 2]
        if d.max() <= 0:
            return d.max()
        pts = hull.points[hull.vertices]
        segs = zip(pts, np.roll(pts, -1, axis=0))
        return min(np.linalg.norm(a + np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1) * (b - a) - p)
                   for a, b in segs)

    return distance(com[:2]), distance(xi)


def test_initial_excursions_match_pinocchio_and_scipy_on_the_standing_episodes():
    seed = 1000
    exc = initial_excursions(3, seed=seed)
    assert exc.shape == (3, 2)
    env = PushRecoveryEnv(pushes=False)
    try:
        for k, s in enumerate(trial_seeds(seed, 3)):  # the seeds of evaluate_standing(seed=1000)
            env.reset(seed=s)
            np.testing.assert_allclose(exc[k], _oracle(env), atol=1e-6)
    finally:
        env.close()
    # The first episodes of seed 1000: the third starts with the DCM outside the feet (chapter 6).
    assert exc[0, 1] < 0 < exc[2, 1]


def test_nominal_start_has_the_com_inside_and_the_dcm_on_it():
    kw = dict(randomize=False, joint_position_std=0.0, joint_velocity_std=0.0)
    exc = initial_excursions(2, seed=0, env_kwargs=kw)
    assert np.all(exc < -0.02)  # centred over the feet, more than 2 cm from any edge
    np.testing.assert_allclose(exc[:, 0], exc[:, 1], atol=1e-9)
    np.testing.assert_allclose(exc[0], exc[1], atol=1e-12)  # no randomness left


def test_success_by_excursion_bins_and_rejects_bad_input():
    x = [-0.05, -0.01, 0.0, 0.02, 0.3]
    ok = np.array([True, True, False, True, False])
    rates, counts = success_by_excursion(x, ok, [-np.inf, 0.0, 0.1, np.inf])
    assert counts.tolist() == [2, 2, 1]
    np.testing.assert_allclose(rates, [1.0, 0.5, 0.0])
    rates, counts = success_by_excursion(x, ok, [1.0, 2.0])
    assert counts.tolist() == [0] and np.isnan(rates[0])
    with pytest.raises(ValueError, match="bool array"):
        success_by_excursion(x, [1, 1, 0, 1, 0], [0, 1])
    with pytest.raises(ValueError, match="bool array"):
        success_by_excursion(x, ok[:3], [0, 1])
    with pytest.raises(ValueError, match="increasing"):
        success_by_excursion(x, ok, [0.1, 0.0])
    with pytest.raises(ValueError, match="increasing"):
        success_by_excursion(x, ok, [0.0])
    with pytest.raises(ValueError, match="excursion"):
        success_by_excursion([[0.0]], np.array([[True]]), [0, 1])
    with pytest.raises(ValueError, match="finite|NaN"):
        success_by_excursion([np.nan], np.array([True]), [0, 1])


def test_landing_table_is_evaluate_standing_and_round_trips(tmp_path):
    table = landing_table({"zero": ZeroPolicy()}, episodes=2, episode_length=0.4, seed=3)
    ref = evaluate_standing(ZeroPolicy(), episodes=2, episode_length=0.4, seed=3)
    np.testing.assert_array_equal(table.stood["zero"], ref.success)
    np.testing.assert_allclose(np.c_[table.com_excursion, table.dcm_excursion], initial_excursions(2, seed=3))
    path = tmp_path / "landing.csv"
    save_landing_table(table, path)
    back = load_landing_table(path)
    assert (back.seed, back.episode_length) == (3, 0.4)
    np.testing.assert_allclose(back.dcm_excursion, table.dcm_excursion, atol=1e-6)
    np.testing.assert_array_equal(back.stood["zero"], table.stood["zero"])
    with pytest.raises(ValueError, match="non-empty dict"):
        landing_table({}, episodes=1)
    with pytest.raises(ValueError, match="episodes"):
        initial_excursions(0)


def test_load_landing_table_rejects_malformed_files(tmp_path):
    table = LandingTable(5, 8.0, np.zeros(3), np.array([0.01, -0.02, 0.0]), {"a": np.array([True, False, True])})
    good = tmp_path / "good.csv"
    save_landing_table(table, good)
    lines = good.read_text().splitlines()
    cases = {
        "header": ["x,y\n1,2"],
        "order": [lines[0], lines[2], lines[1], lines[3]],
        "seeds": [lines[0], lines[1].replace(f",{trial_seeds(5, 3)[0]},", ",1,"), *lines[2:]],
        "mixed": [lines[0], *lines[1:3], lines[3].replace(",5,8.0", ",6,8.0")],
    }
    for name, content in cases.items():
        bad = tmp_path / f"{name}.csv"
        bad.write_text("\n".join(content) + "\n")
        with pytest.raises(ValueError):
            load_landing_table(bad)


def test_landing_table_cli_writes_the_table(monkeypatch, tmp_path, capsys):
    from adherent_lite import cli
    from adherent_lite.envs import landing

    calls = []

    def fake(policies, episodes, episode_length, seed, progress=None, workers=1):
        calls.append((sorted(policies), episodes, episode_length, seed, workers))
        return LandingTable(seed, episode_length, np.zeros(2), np.array([0.01, -0.01]),
                            {n: np.array([False, True]) for n in policies})

    monkeypatch.setattr(landing, "landing_table", fake)
    out = tmp_path / "t.csv"
    assert cli.main(["landing-table", "--out", str(out), "--episodes", "2", "--seed", "7",
                     "--episode-length", "3", "--workers", "2"]) == 0
    assert calls == [(["posture_return", "shipped", "zero"], 2, 3.0, 7, 2)]
    assert load_landing_table(out).stood["shipped"].tolist() == [False, True]
    assert "outside the feet at the reset in 1" in capsys.readouterr().out
    assert cli.DELEGATED["landing-table"][:2] == ("adherent_lite.envs.landing", landing_table_main.__name__)
