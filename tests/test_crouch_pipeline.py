"""Crouching end to end (thesis §6.3.2): the generator's head block and crouch button, the crouching
MANN, the joystick's 4th field, the QP without the torso task, the controller's height offset."""

import numpy as np
import pytest
import torch

from adherent_lite.mann.crouch import HeadTargets, blend_head, desired_head_trajectory
from adherent_lite.mann.features import CURRENT, HEAD_LAYOUT
from adherent_lite.mann.generator import TrajectoryGenerator
from adherent_lite.mann.head import head_features, head_positions
from adherent_lite.mann.model import MANN

SMALL = dict(hidden=(16, 16), gating_hidden=(4, 4))
TARGETS = HeadTargets(upright=(-0.02, 0.86), crouched=(-0.14, 0.70))


def head_model(seed=0):
    """A small random crouching-size MANN (161 -> 113) whose outputs stay near a standing robot."""
    from adherent_lite.retarget.wbgr import robot_reference_joints
    from adherent_lite.robots import icub

    torch.manual_seed(seed)
    net = MANN(input_size=HEAD_LAYOUT.input_size, output_size=HEAD_LAYOUT.output_size, **SMALL)
    y_mean = np.zeros(HEAD_LAYOUT.output_size)
    y_mean[HEAD_LAYOUT.y["D"]] = HEAD_LAYOUT.flatten(np.tile([1.0, 0.0], (6, 1)))
    y_mean[HEAD_LAYOUT.y["H"]] = HEAD_LAYOUT.flatten(np.tile(TARGETS.upright, (6, 1)))
    y_mean[HEAD_LAYOUT.y["s"]] = robot_reference_joints(icub())
    y_std = np.full(HEAD_LAYOUT.output_size, 0.01)
    net.set_normalization(np.zeros(HEAD_LAYOUT.input_size), np.ones(HEAD_LAYOUT.input_size), y_mean, y_std)
    return net.eval()


def test_head_block_of_the_input_is_the_generated_past_and_the_blended_future():
    gen = TrajectoryGenerator(head_model(), head_targets=TARGETS)
    assert gen.crouching and gen.layout is HEAD_LAYOUT
    buttons = [False, False, False, True, True, True]
    inputs, states = [], []
    for b in buttons:
        states.append(gen.step((1.0, 0.0), (1.0, 0.0), crouch=b))
        inputs.append(gen.last_input.copy())
    traj = gen.trajectory()
    # the recorded head positions equal forward kinematics of the generated frames (the oracle)
    assert np.allclose(traj.metadata["head_positions"], head_positions(traj), atol=1e-9)
    assert traj.metadata["crouch"].tolist() == [False] + buttons
    assert [s.crouch for s in states] == buttons
    h = head_features(traj)
    Y = gen.model.predict(np.array(inputs))
    for k in range(1, len(buttons)):
        H = HEAD_LAYOUT.points(inputs[k][HEAD_LAYOUT.x["H"]])
        # past and current points: h of the generated frames -50, -40, ..., 0 (the initial one before the start)
        assert np.allclose(H[:CURRENT + 1], h[np.clip(np.arange(-50, 1, 10) + k, 0, None)], atol=1e-9)
        # future: the previous prediction blended with the button (Eq. 5.4.3, tau_H 1.5)
        predicted = HEAD_LAYOUT.points(Y[k - 1][HEAD_LAYOUT.y["H"]])
        desired = desired_head_trajectory(buttons[k], TARGETS)
        assert np.allclose(H[CURRENT + 1:], blend_head(predicted, desired), atol=1e-5)
        assert np.allclose(H[-1], TARGETS.crouched if buttons[k] else TARGETS.upright, atol=1e-6)


def test_targets_default_to_the_model_metadata_then_the_thesis():
    from adherent_lite.mann.crouch import THESIS_HEAD_TARGETS

    model = head_model()
    assert TrajectoryGenerator(model).head_targets == THESIS_HEAD_TARGETS
    model.metadata = {"head_targets": TARGETS.to_dict()}
    assert TrajectoryGenerator(model).head_targets == TARGETS


def test_crouch_button_errors():
    upright = MANN(**SMALL)
    with pytest.raises(ValueError, match="crouch=True needs a MANN trained with the head features"):
        TrajectoryGenerator(upright).step((1.0, 0.0), (1.0, 0.0), crouch=True)
    TrajectoryGenerator(upright).step((1.0, 0.0), (1.0, 0.0), crouch=False)  # the upright model ignores False
    with pytest.raises(TypeError, match="crouch must be True or False"):
        TrajectoryGenerator(head_model()).step((1.0, 0.0), (1.0, 0.0), crouch="yes")
    with pytest.raises(TypeError, match="head_targets must be a HeadTargets"):
        TrajectoryGenerator(head_model(), head_targets=(0.0, 0.8))
    with pytest.raises(ValueError, match="161 to 113"):
        TrajectoryGenerator(MANN(input_size=150, output_size=101, **SMALL))


def test_pretrained_crouching_mann():
    from adherent_lite.mann import load_pretrained_mann

    model = load_pretrained_mann(crouching=True)
    assert (model.input_size, model.output_size) == (161, 113)
    targets = HeadTargets(**model.metadata["head_targets"])
    dz = targets.difference[1]
    assert -0.25 < dz < -0.08  # the crouched head is lower, by about Table 6.4's 15 cm
    with pytest.raises(TypeError, match="crouching must be True or False"):
        load_pretrained_mann(crouching="yes")


def test_joystick_script_crouch_field():
    from adherent_lite.walking import JoystickScript

    js = JoystickScript([(0.0, (0, 0), (1, 0), False), (1.0, (1, 0), (1, 0)), (6.0, (1, 0), (1, 0), True)])
    assert [js.crouch_at(t) for t in (0.0, 3.0, 6.0, 9.0)] == [False, False, True, True] and js.crouches
    assert not JoystickScript([(0.0, (1, 0), (1, 0))]).crouches
    with pytest.raises(ValueError, match="4th field, the crouch button, must be True or False"):
        JoystickScript([(0.0, (0, 0), (1, 0), "crouch")])
    with pytest.raises(ValueError, match=r"\[, crouch bool\]"):
        JoystickScript([(0.0, (0, 0), (1, 0), True, 1)])


def test_controller_height_offset_and_lowering():
    from adherent_lite.control import straight_walk
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub
    from adherent_lite.walking.controller import Gains, WalkingController

    robot = icub()
    kin = Kinematics.from_robot(robot)
    t = np.arange(0.0, 3.0, 0.01)
    steps = straight_walk(2, step_length=0.05, step_width=0.14)
    offset = -0.05 * np.clip(t - 1.5, 0.0, 1.0)
    ctrl = WalkingController(kin, steps, t, 0.01, 0.5, np.array([0.0, 0.0, 0.55]), robot.joint_indices("controlled"),
                             robot.lower_limits, robot.upper_limits, height_offset=offset)
    z = np.array([ctrl.com_height(k) for k in range(len(t))])
    assert np.isclose(z[0, 0], 0.55) and np.isclose(z[0, 1], 0.0)
    k1 = int(round(Gains().lowering_time / 0.01))
    assert np.isclose(z[k1, 0], 0.55 - Gains().com_lowering) and abs(z[k1, 1]) < 1e-9
    assert np.allclose(z[t >= 2.6, 0], 0.55 - Gains().com_lowering - 0.05)
    assert np.allclose(np.gradient(z[:, 0], 0.01)[5:-5], z[5:-5, 1], atol=2e-3)  # the rate is the derivative
    with pytest.raises(ValueError, match="height_offset"):
        WalkingController(kin, steps, t, 0.01, 0.5, np.array([0.0, 0.0, 0.55]), robot.joint_indices("controlled"),
                          robot.lower_limits, robot.upper_limits, height_offset=offset[:-1])
    with pytest.raises(ValueError, match="com_lowering"):
        WalkingController(kin, steps, t, 0.01, 0.5, np.array([0.0, 0.0, 0.55]), robot.joint_indices("controlled"),
                          robot.lower_limits, robot.upper_limits, gains=Gains(com_lowering=0.6))


def test_torso_task_is_off_while_crouching_and_returns_along_a_smooth_step():
    """§6.3.2 switches the torso task off while crouching; ours brings it back over Gains.torso_return."""
    from adherent_lite.control import straight_walk
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub
    from adherent_lite.walking.controller import Gains, WalkingController

    robot = icub()
    t = np.arange(0.0, 6.0, 0.01)
    crouch = (t >= 1.0) & (t < 2.0)

    def shares(**gains):
        ctrl = WalkingController(Kinematics.from_robot(robot), straight_walk(2, step_length=0.05, step_width=0.14), t,
                                 0.01, 0.5, np.array([0.0, 0.0, 0.55]), robot.joint_indices("controlled"),
                                 robot.lower_limits, robot.upper_limits, gains=Gains(**gains))
        return np.array([ctrl.torso_share(k, c) for k, c in enumerate(crouch)])

    w = shares(torso_return=2.0)
    assert np.all(w[t < 1.0] == 1.0) and np.all(w[crouch] == 0.0)          # on, then off while crouched
    u = (t[t >= 2.0] - 2.0) / 2.0
    assert np.allclose(w[t >= 2.0], np.where(u < 1, 3 * u**2 - 2 * u**3, 1.0))  # closed-form smooth step
    assert np.all(np.diff(w[t >= 2.0]) >= 0) and w[-1] == 1.0
    assert np.array_equal(shares(torso_return=0.0), (~crouch).astype(float))  # 0: the thesis' switch
    with pytest.raises(ValueError, match="torso_return must be >= 0"):
        shares(torso_return=-1.0)
    with pytest.raises(ValueError, match="torso_return must be >= 0"):
        shares(torso_return=float("nan"))


def test_a_crouching_script_needs_the_mann_source():
    from adherent_lite.walking import JoystickScript, simulate_walking

    script = JoystickScript([(0.0, (0, 0), (1, 0), False), (1.0, (1, 0), (1, 0), True)])
    with pytest.raises(ValueError, match="crouch button needs the MANN source"):
        simulate_walking(script, duration=2.0, footsteps="nominal")


def test_the_com_height_reference_follows_a_share_of_the_generated_crouch(monkeypatch):
    """simulate_walking hands the controller crouch_height times the source's smoothed CoM height
    change (captured at the controller's construction); a share outside [0, 1] is refused."""
    import adherent_lite.walking.simulate as simulate
    from adherent_lite.walking import JoystickScript, simulate_walking

    captured = []

    class Stop(Exception):
        pass

    def fake_controller(*args, height_offset=None, **kwargs):
        captured.append(height_offset)
        raise Stop

    monkeypatch.setattr(simulate, "WalkingController", fake_controller)
    script = JoystickScript([(0.0, (0, 0), (1, 0), False), (1.0, (1, 0), (1, 0), True)])
    for share in (1.0, 0.5, 0.0):
        with pytest.raises(Stop):
            simulate_walking(script, duration=4.0, crouch_height=share)
    full, half, none = captured
    assert full.min() < -0.03                       # the generated crouch lowers the CoM by centimetres
    np.testing.assert_allclose(half, 0.5 * full)
    assert not np.any(none)
    assert simulate.CROUCH_HEIGHT_SHARE == 0.5
    with pytest.raises(ValueError, match="crouch_height"):
        simulate_walking(script, duration=4.0, crouch_height=1.5)


def test_settled_and_walking_frames():
    from adherent_lite.walking.crouching import settled, walking_frames

    flags = np.array([False] * 5 + [True] * 5)
    assert settled(flags, 0.5, 1.0).tolist() == [False, False, True, True, True, False, False, True, True, True]
    t = np.arange(0.0, 4.0, 0.01)
    x = np.where(t < 2.0, 0.0, 0.2 * (t - 2.0))  # stands 2 s, then walks at 0.2 m/s
    walking = walking_frames(np.c_[x, np.zeros_like(x)], 0.01)
    assert not walking[t < 1.7].any() and walking[(t > 2.3) & (t < 3.7)].all()
    with pytest.raises(ValueError, match="boolean"):
        settled(np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="positions must be"):
        walking_frames(np.zeros((5, 4)), 0.1)


def test_generated_head_means_match_compare_head_on_the_selected_frames():
    from adherent_lite.mann.evaluation import generate
    from adherent_lite.mann.head import compare_head, head_features_of
    from adherent_lite.walking.crouching import generated_head, settled, walking_frames

    gen = generate(head_model(), [(0.0, (1, 0), (1, 0)), (2.0, (1, 0), (1, 0), True)], 4.0, head_targets=TARGETS)
    traj = gen.trajectory()
    crouch = traj.metadata["crouch"]
    keep = settled(crouch, 1 / 60, 0.5) & walking_frames(traj.base_poses[:, :3, 3], 1 / 60, 0.0)
    h = head_features_of(traj.base_poses, traj.metadata["head_positions"])
    expected = {"crouched": h[keep & crouch].mean(0), "upright": h[keep & ~crouch].mean(0)}
    got = generated_head(traj, settle=0.5, min_speed=0.0)
    assert np.allclose(got["crouched"], expected["crouched"]) and np.allclose(got["upright"], expected["upright"])
    assert got == compare_head(h, crouch, keep)
    upright = generate(MANN(**SMALL), [(0.0, (1, 0), (1, 0))], 0.5).trajectory()
    with pytest.raises(ValueError, match="no crouched walking frames"):  # never crouched: nothing to compare
        generated_head(upright)
    with pytest.raises(TypeError, match="RetargetedTrajectory"):
        generated_head(gen)


def _tiny_run(folder, rng, sizes, rows=16, **architecture):
    """A one-epoch MANN of the given (input, output) sizes saved as a training run, folder/mann.pt."""
    from adherent_lite.mann.train import train_mann

    model = train_mann(rng.normal(size=(rows, sizes[0])), rng.normal(size=(rows, sizes[1])), epochs=1,
                       hidden=(8, 8), gating_hidden=(4, 4), progress=False, **architecture)
    folder.mkdir()
    model.save(folder / "mann.pt", metadata=model.metadata)
    return folder


def test_release_stores_the_button_targets_the_tables_and_the_k_comparison(tmp_path, monkeypatch):
    import adherent_lite.mann.evaluation as evaluation
    from adherent_lite.mann.model import load_mann
    from adherent_lite.mann.release import release_crouching

    rng = np.random.default_rng(0)
    for k in (2, 3):
        _tiny_run(tmp_path / f"k{k}", rng, (HEAD_LAYOUT.input_size, HEAD_LAYOUT.output_size), rows=64, n_experts=k)

    class Dataset:  # what release_crouching reads
        X = rng.normal(size=(40, HEAD_LAYOUT.input_size))
        Y = rng.normal(size=(40, HEAD_LAYOUT.output_size))
        crouch = np.repeat([0.0, 0.3, 0.8, 1.0], 10)
        test = np.arange(40) % 2 == 0

        def mask(self, split):
            return self.test if split == "test" else ~self.test

        def head_targets(self):
            return {"upright": np.array([-0.02, 0.86]), "difference": np.array([-0.12, -0.15])}

        def minutes_table(self):
            return [{"source": "synthetic", "category": "forward", "crouched": True, "minutes": 3.8}]

    seen = []

    def report(model):  # untrained models do not walk: crouch_report's numbers are the notebook's job
        seen.append((model.n_experts, model.metadata["head_targets"]))
        return {"directions": {"forward": {"travelled_m": 1.0 * model.n_experts}, "forward_crouched": {}},
                "table_6_4": {"difference": (0.1, 0.1)}, "t": np.arange(13) / 60,
                "blending": np.full((13, model.n_experts), 1.0 / model.n_experts)}

    monkeypatch.setattr(evaluation, "crouch_report", report)
    meta = release_crouching(tmp_path / "k2", tmp_path / "out.pt", [tmp_path / "k3"], dataset=Dataset())
    assert [k for k, _ in seen] == [2, 3] and seen[0][1] == meta["head_targets"]  # reports see the button targets
    assert meta["k_comparison"]["3"]["directions"]["forward"]["travelled_m"] == 3.0
    saved = load_mann(tmp_path / "out.pt")
    assert saved.n_experts == 2  # (metadata compared key by key: the loss history holds NaN, no validation set)
    for key in ("head_targets", "joystick_axes", "minutes_table"):
        assert saved.metadata[key] == meta[key]
    assert {k: v["directions"] for k, v in saved.metadata["k_comparison"].items()} == \
        {k: v["directions"] for k, v in meta["k_comparison"].items()}
    assert np.allclose(HeadTargets(**meta["head_targets"]).crouched, [-0.14, 0.71])
    assert set(meta["k_comparison"]) == {"2", "3"} and meta["minutes_table"][0]["minutes"] == 3.8
    row = meta["k_comparison"]["3"]
    assert np.allclose(row["blending_t"], [0.0, 0.1, 0.2]) and np.shape(row["blending"]) == (3, 3)  # 10 Hz
    k3, d = load_mann(tmp_path / "k3" / "mann.pt"), Dataset()
    for name, rows in (("upright", d.test & (d.crouch == 0)), ("crouched", d.test & (d.crouch >= 0.5))):
        oracle = evaluation.joint_rmse(k3.predict(d.X[rows]), d.Y[rows], d.X[rows])
        assert np.isclose(row["test_rmse"][name]["mann_deg"], oracle.mann_deg)
        assert np.isclose(row["test_rmse"][name]["persistence_deg"], oracle.persistence_deg)
        assert row["test_rmse"][name]["samples"] == int(rows.sum())
    assert set(meta["k_comparison"]["3"]["directions"]) >= {"forward", "forward_crouched"}
    upright = _tiny_run(tmp_path / "up", rng, (137, 101))
    with pytest.raises(ValueError, match="a crouching one has 161"):
        release_crouching(upright, tmp_path / "bad.pt", dataset=Dataset())


def test_upright_release_stores_the_axes_the_table_and_the_stop_report(tmp_path):
    from adherent_lite.mann.model import load_mann
    from adherent_lite.mann.release import JOYSTICK_AXES, STOP_TESTS, release_upright
    from adherent_lite.mann.stopping import stop_test

    rng = np.random.default_rng(0)
    run = _tiny_run(tmp_path / "up", rng, (137, 101), rows=64)

    class Dataset:
        def minutes_table(self):
            return [{"source": "synthetic", "category": "forward", "crouched": False, "minutes": 8.2}]

    meta = release_upright(run, tmp_path / "out.pt", dataset=Dataset(), base=run / "mann.pt")
    saved = load_mann(tmp_path / "out.pt")
    assert len(meta["recorded_stops"]) == 2 and meta["one_step"]["recorded_stops"] == meta["recorded_stops"]
    assert meta["one_step"]["stop_report"]["rest"]["drift_m"] == pytest.approx(meta["stop_report"]["rest"]["drift_m"])
    assert tuple(saved.metadata["joystick_axes"]) == JOYSTICK_AXES and saved.metadata["minutes_table"][0]["minutes"] == 8.2
    assert set(meta["stop_report"]) == set(STOP_TESTS)
    direct = stop_test(saved, walk=STOP_TESTS["forward"], walk_seconds=4.0)  # the stored numbers are the test's
    for key in ("walked_m", "drift_m", "steps_after"):
        assert meta["stop_report"]["forward"][key] == pytest.approx(direct[key], abs=1e-3)
    crouching = _tiny_run(tmp_path / "cr", rng, (161, 113))
    with pytest.raises(ValueError, match="an upright one has 137"):
        release_upright(crouching, tmp_path / "bad.pt", dataset=Dataset())


def test_crouch_rmse_needs_crouch_levels_and_both_groups():
    from types import SimpleNamespace

    from adherent_lite.mann.evaluation import crouch_rmse

    model = head_model()
    X, Y = np.zeros((4, HEAD_LAYOUT.input_size)), np.zeros((4, HEAD_LAYOUT.output_size))
    test = np.ones(4, bool)
    with pytest.raises(ValueError, match="no crouch levels"):
        crouch_rmse(model, SimpleNamespace(X=X, Y=Y, crouch=None, mask=lambda split: test))
    with pytest.raises(ValueError, match="no crouched rows"):
        crouch_rmse(model, SimpleNamespace(X=X, Y=Y, crouch=np.zeros(4), mask=lambda split: test))
