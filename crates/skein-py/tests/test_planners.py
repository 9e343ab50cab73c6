"""skein.plan_leader and skein.plan_switch: limits held in continuous time, the region kept,
switching plans apart by 2r + margin."""

import numpy as np
import pytest
import skein

LIMITS = (1.0, 2.0, 4.0)


def test_the_leader_plans_towards_its_target_within_limits_and_region():
    region = skein.Box([-1, -1, 0], [6, 1, 2])
    plan = skein.plan_leader([0, 0, 1], [5, 0, 1], LIMITS, region)
    assert plan.status == "solved" and plan.solved and plan.reason is None
    c = plan.check
    assert c["speed_ratio"] <= 1 + 1e-6 and c["accel_ratio"] <= 1 + 1e-6 and c["jerk_ratio"] <= 1 + 1e-6
    assert c["region_violation"] <= 1e-9
    s = plan.sample(0.001)
    assert s["t"][0] == plan.t0 == 0.0 and abs(s["t"][-1] - plan.t1) < 1e-12
    assert np.allclose(s["p"][0], [0, 0, 1]) and s["p"][-1][0] > 0.5
    assert np.all(np.linalg.norm(s["v"], axis=1) <= LIMITS[0] * (1 + 1e-6))
    assert np.all(np.linalg.norm(s["j"], axis=1) <= LIMITS[2] * (1 + 1e-6))
    # The samples are one exact motion: velocity is the derivative of position.
    dp = np.diff(s["p"], axis=0) / np.diff(s["t"])[:, None]
    vm = 0.5 * (s["v"][1:] + s["v"][:-1])
    assert np.max(np.abs(dp - vm)) < 1e-5


def test_a_moving_start_and_settings():
    start = [[0, 0, 1], [0.5, 0, 0], [0, 0, 0]]
    plan = skein.plan_leader(start, [3, 0, 1], {"v_max": 1.0, "a_max": 2.0, "j_max": 4.0}, None, t0=2.0, steps=10, horizon=3.0)
    assert plan.solved and plan.t0 == 2.0 and abs(plan.t1 - 5.0) < 1e-9
    assert np.allclose(plan.sample(0.5)["v"][0], [0.5, 0, 0])
    for f in ["sparse", "condensed"]:
        other = skein.plan_leader(start, [3, 0, 1], LIMITS, None, t0=2.0, steps=10, horizon=3.0, formulation=f)
        assert other.solved and abs(other.cost - plan.cost) <= 1e-4 * max(1.0, plan.cost)


def test_a_start_outside_the_region_is_an_infeasible_start_not_an_error():
    plan = skein.plan_leader([3, 0, 1], [5, 0, 1], LIMITS, skein.Box([-1, -1, 0], [1, 1, 2]))
    assert plan.status == "infeasible_start" and plan.reason and not plan.solved
    with pytest.raises(ValueError, match="plan: has no trajectory"):
        plan.sample()


def test_two_agents_swap_sides_apart_by_their_corridor():
    radius, margin = 0.1, 0.02
    region = skein.Box([-1, -1, 0], [2, 1, 2])
    a0, b0 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.05, 1.0])
    hold_a, hold_b = skein.Plan.hold(0.0, a0), skein.Plan.hold(0.0, b0)
    kw = dict(radius=radius, margin=margin, horizon=4.0)
    pa = skein.plan_switch(a0, b0, (2, 3, 5), region, previous=hold_a, neighbours=[(2, hold_b)], me=1, **kw)
    pb = skein.plan_switch(b0, a0, (2, 3, 5), region, previous=hold_b, neighbours=[(1, hold_a)], me=2, **kw)
    assert pa.solved and pb.solved
    assert abs(pa.separation - np.linalg.norm(b0 - a0)) < 1e-9
    sa, sb = pa.sample(0.001), pb.sample(0.001)
    gap = np.linalg.norm(sa["p"] - sb["p"], axis=1)
    assert gap.min() >= 2 * radius + margin - 1e-6, f"closest {gap.min():.4f} m"
    assert np.linalg.norm(sa["v"][-1]) < 1e-6, "every switching plan ends at rest"


def test_a_neighbour_given_as_a_position_holds_still():
    p = skein.plan_switch([0, 0, 1], [1, 0, 1], (2, 3, 5), skein.Box([-1, -1, 0], [2, 1, 2]), neighbours=[(2, [0, 0.5, 1])], horizon=4.0)
    assert p.solved and p.separation == pytest.approx(0.5)
    end = p.sample(0.1)["p"][-1]
    assert np.linalg.norm(end - [1, 0, 1]) < 0.05
