"""Footstep plans and their support phases (adherent_lite.control.footsteps)."""

import math

import numpy as np
import pytest

from adherent_lite.control import Footstep, contact_schedule, straight_walk

INF = math.inf


def brief_plan():
    return [Footstep(foot="left", position=(0.0, 0.08), yaw=0.0, t_on=0.0, t_off=1.6),
            Footstep(foot="right", position=(0.0, -0.08), yaw=0.0, t_on=0.0, t_off=0.8),
            Footstep(foot="right", position=(0.2, -0.08), yaw=0.0, t_on=1.2, t_off=INF),
            Footstep(foot="left", position=(0.2, 0.08), yaw=0.0, t_on=2.0, t_off=INF)]


def test_phases_of_the_brief_plan():
    sched = contact_schedule(brief_plan())
    kinds = [(p.kind, p.t_start, p.t_end, p.contacts) for p in sched.phases]
    assert kinds == [("DS", 0.0, 0.8, (0, 1)), ("SS", 0.8, 1.2, (0,)), ("DS", 1.2, 1.6, (0, 2)),
                     ("SS", 1.6, 2.0, (2,)), ("DS", 2.0, INF, (3, 2))]
    assert np.allclose(sched.midpoint(sched.phases[-1]), [0.2, 0.0])
    assert sched.foot_contacts("right") == (1, 2)
    # order of the list does not matter
    shuffled = contact_schedule(brief_plan()[::-1])
    assert [(p.kind, p.t_start) for p in shuffled.phases] == [(p.kind, p.t_start) for p in sched.phases]


def test_phase_count_matches_active_contacts_at_random_times():
    plan = straight_walk(7, ss_duration=0.7, ds_duration=0.25, initial_ds_duration=0.9)
    sched = contact_schedule(plan)
    rng = np.random.default_rng(0)
    for t in rng.uniform(0, sched.phases[-1].t_start + 1.0, 200):
        active = sum(bool(s.active(t)) for s in plan)
        (phase,) = [p for p in sched.phases if p.t_start <= t < p.t_end]
        assert active == len(phase.contacts) == (2 if phase.kind == "DS" else 1)


def test_straight_walk_layout():
    plan = straight_walk(5, step_length=0.1, step_width=0.16)
    sched = contact_schedule(plan)
    assert len(sched.single_supports) == 5
    final = [plan[i].position for i in sched.phases[-1].contacts]
    assert sorted(final) == [(0.4, -0.08), (0.4, 0.08)]
    with pytest.raises(ValueError, match="n_steps"):
        straight_walk(0)
    with pytest.raises(ValueError, match="first_foot"):
        straight_walk(2, first_foot="middle")


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(foot="centre"), ValueError, "foot must be one of"),
        (dict(position=(0.0, np.nan)), ValueError, "position must be finite"),
        (dict(position=(0.0, 0.1, 0.0)), ValueError, "pair"),
        (dict(position="far"), TypeError, "position"),
        (dict(yaw=np.nan), ValueError, "yaw must be finite"),
        (dict(t_on=np.nan), ValueError, "t_on must be finite"),
        (dict(t_on=1.0, t_off=0.5), ValueError, "t_off must be later than t_on"),
        (dict(t_on=1.0, t_off=1.0), ValueError, "t_off must be later than t_on"),
        (dict(t_off=np.nan), ValueError, "t_off must be finite"),
        (dict(t_on=-INF), ValueError, "t_on must be finite"),
    ],
)
def test_footstep_rejects_bad_fields(kwargs, error, match):
    fields = dict(foot="left", position=(0.0, 0.0), yaw=0.0, t_on=0.0, t_off=1.0) | kwargs
    with pytest.raises(error, match=match):
        Footstep(**fields)


def replace(plan, index, **changes):
    s = plan[index]
    fields = dict(foot=s.foot, position=s.position, yaw=s.yaw, t_on=s.t_on, t_off=s.t_off) | changes
    return plan[:index] + [Footstep(**fields)] + plan[index + 1:]


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda p: replace(p, 2, t_on=0.7), "overlapping contacts of the right foot"),
        (lambda p: replace(p, 2, t_on=0.8), "overlapping contacts of the right foot"),
        (lambda p: p + [Footstep("left", (0.4, 0.08), t_on=3.0)], "overlapping contacts of the left foot"),
        (lambda p: replace(p, 1, t_on=0.1), "start in double support"),
        (lambda p: [s for s in p if s.foot == "left"], "no contact for the right foot"),
        (lambda p: replace(p, 3, t_off=5.0), "end in double support"),
        (lambda p: replace(p, 2, t_on=1.7), "flight phase"),
        (lambda p: replace(p, 2, t_on=1.6), "without double support"),
        (lambda p: [Footstep("left", (0, 0.1)), Footstep("right", (0, -0.1))], "no step"),
        (lambda p: [], "empty plan"),
    ],
)
def test_bad_plans_are_rejected(make, match):
    with pytest.raises(ValueError, match=match):
        contact_schedule(make(brief_plan()))


def test_non_footstep_items_are_rejected():
    with pytest.raises(TypeError, match=r"steps\[1\] must be a Footstep"):
        contact_schedule([brief_plan()[0], {"foot": "right"}])
    with pytest.raises(TypeError, match="sequence of Footstep"):
        contact_schedule(brief_plan()[0])
