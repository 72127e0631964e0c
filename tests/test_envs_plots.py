"""Plot helpers of the push-recovery chapter: data read back from CSVs and drawn values checked."""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from adherent_lite.envs.evaluation import PlanarPushResult, RandomPushResult  # noqa: E402
from adherent_lite.envs.plots import (  # noqa: E402
    plot_consecutive_pushes, plot_learning_curves, plot_reward_components, plot_success_map, plot_time_standing,
    read_progress, reward_components_per_step, time_standing,
)
from adherent_lite.envs.rewards import TABLE_4_2, TERM_NAMES  # noqa: E402


def _csv(rows=3):
    cols = ["iteration", "timesteps", "ep_return_mean", "ep_length_mean"] + [f"reward_terms/{n}" for n in TERM_NAMES]
    lines = [",".join(cols)]
    for k in range(rows):
        lines.append(",".join(str(v) for v in [k + 1, 100 * (k + 1), 10.0 * k, 25.0 * (k + 1)]
                              + [float(t.weight) * 25.0 * (k + 1) * 0.5 for t in TABLE_4_2]))
    return "\n".join(lines) + "\n"


def test_read_progress_from_path_and_stream(tmp_path):
    path = tmp_path / "progress.csv"
    path.write_text(_csv())
    a, b = read_progress(path), read_progress(io.StringIO(_csv()))
    assert a.keys() == b.keys() and len(a) == 4 + 12
    np.testing.assert_array_equal(a["timesteps"], [100, 200, 300])
    np.testing.assert_array_equal(a["ep_length_mean"], b["ep_length_mean"])


def test_read_progress_rejects_bad_sources(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_progress(tmp_path / "nope.csv")
    with pytest.raises(TypeError, match="path or a text stream"):
        read_progress(3)
    with pytest.raises(ValueError, match="no data rows"):
        read_progress(io.StringIO("timesteps\n"))
    with pytest.raises(ValueError, match="'timesteps' column"):
        read_progress(io.StringIO("a,b\n1,2\n"))


def test_components_per_step_is_sum_over_length():
    per_step = reward_components_per_step(read_progress(io.StringIO(_csv())))
    assert set(per_step) == set(TERM_NAMES)
    for t in TABLE_4_2:  # the fake log holds half the weight per step at every row
        np.testing.assert_allclose(per_step[t.name], 0.5 * t.weight)
    with pytest.raises(ValueError, match="ep_length_mean"):
        reward_components_per_step({"timesteps": np.ones(2)})


def test_learning_curve_and_component_plots_draw_the_data():
    p = read_progress(io.StringIO(_csv()))
    axes = plot_learning_curves(p)
    np.testing.assert_allclose(axes[1].lines[0].get_ydata(), p["ep_length_mean"] * 0.04)
    axes = plot_reward_components(p)
    assert len(axes) == 12
    postural = [ax for ax in axes if ax.get_title().startswith("postural")][0]
    np.testing.assert_allclose(postural.lines[0].get_ydata(), 5.0)
    with pytest.raises(ValueError, match="lacks the reward terms"):
        plot_reward_components({"timesteps": p["timesteps"], "ep_length_mean": p["ep_length_mean"]})
    with pytest.raises(ValueError, match="ep_return_mean"):
        plot_learning_curves({"timesteps": p["timesteps"]})
    # A curriculum run's level goes on a second axis of the duration plot.
    level = np.linspace(0.25, 1.0, len(p["timesteps"]))
    axes = plot_learning_curves({**p, "curriculum_level": level})
    twin = [ax for ax in axes[1].figure.axes if ax is not axes[1] and ax.bbox.bounds == axes[1].bbox.bounds]
    assert len(twin) == 1
    np.testing.assert_allclose(twin[0].lines[0].get_ydata(), level)
    plt.close("all")


def test_success_and_consecutive_maps_show_the_rates():
    success = np.zeros((2, 3, 2), bool)
    success[0, :, 0] = True
    planar = PlanarPushResult(np.array([100.0, 200.0]), np.arange(3) * 2 * np.pi / 3, success,
                              np.full(success.shape, np.nan), 1.0, 0.2, 3.0, 7.0)
    ax, image = plot_success_map(planar)
    np.testing.assert_allclose(image.get_array(), [[0.5, 0.5, 0.5], [0, 0, 0]])
    consecutive = np.array([[[2, 4]], [[1, 1]]])
    rand = RandomPushResult(np.array([100.0, 200.0]), np.array([0.2]), "root_link", consecutive,
                            consecutive, np.zeros_like(consecutive, bool), 20.0, 3.0)
    ax, image = plot_consecutive_pushes(rand)
    np.testing.assert_allclose(image.get_array(), [[3.0], [1.0]])
    planar.success = success[:, :2]
    with pytest.raises(ValueError, match="does not match"):
        plot_success_map(planar)
    plt.close("all")


def test_time_standing_counts_the_window_for_survivors_and_fall_times_otherwise():
    success = np.array([[[True, False], [False, False]]])
    falls = np.array([[[np.nan, 4.0], [2.5, 3.5]]])
    r = PlanarPushResult(np.array([200.0]), np.array([0.0, np.pi]), success, falls, 1.0, 0.2, 3.0, 7.0)
    np.testing.assert_allclose(time_standing(r, 200.0), [(4.0 + 1.0) / 2, (-0.5 + 0.5) / 2])
    ax = plot_time_standing({"a": r}, 200.0)
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [2.5, 0.0, 2.5])
    with pytest.raises(ValueError, match="not in the result"):
        time_standing(r, 100.0)
    with pytest.raises(ValueError, match="empty"):
        plot_time_standing({}, 200.0)
    plt.close("all")


def test_standing_episodes_plot_the_episode_length_for_survivors():
    from adherent_lite.envs.evaluation import StandingResult
    from adherent_lite.envs.plots import plot_standing_episodes

    a = StandingResult(20.0, np.array([True, False, True]), np.array([np.nan, 1.5, np.nan]))
    b = StandingResult(20.0, np.array([False]), np.array([0.7]))
    ax = plot_standing_episodes({"a": a, "b": b})
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [20.0, 1.5, 20.0])
    np.testing.assert_allclose(ax.lines[1].get_ydata(), [0.7])
    with pytest.raises(ValueError, match="empty"):
        plot_standing_episodes({})
    plt.close("all")


def test_landing_difficulty_bars_are_the_binned_shares():
    from adherent_lite.envs.landing import LandingTable
    from adherent_lite.envs.plots import plot_landing_difficulty

    table = LandingTable(0, 8.0, np.zeros(4), np.array([-0.05, -0.01, 0.01, 0.2]),
                         {"a": np.array([True, False, False, False]), "b": np.array([True, True, True, False])})
    ax = plot_landing_difficulty(table, [-np.inf, 0.0, 0.1])
    heights = [p.get_height() for p in ax.patches]
    np.testing.assert_allclose(heights, [0.5, 0.0, 1.0, 1.0])  # a per bin, then b per bin (0.2 m lies beyond)
    assert "2 ep." in ax.get_xticklabels()[0].get_text() and "1 ep." in ax.get_xticklabels()[1].get_text()
    with pytest.raises(ValueError, match="increasing"):
        plot_landing_difficulty(table, [0.1, 0.0])
    plt.close("all")
