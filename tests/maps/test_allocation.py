"""Claims: leases, deterministic conflict resolution, the thesis' vicinity filter and gain discount."""

from __future__ import annotations

import numpy as np
import pytest

from maps.allocation import (
    Allocation,
    claim_disks,
    gain_weight,
    split_allocations,
    thesis_filter,
    winning_claims,
)
from maps.frontiers import Frontier
from maps.grid import GridSpec


def claim(agent_id, x, y, cost=10.0, expiry=1000, radius=10.0):
    return Allocation(agent_id, (x, y), radius, expiry, cost)


def frontier_at(x, y):
    return Frontier(1, 5, (y, x), (int(y), int(x)), (x, y), 1.0, 1.0, 10.0, 10.0)


def test_expired_leases_are_ignored_and_own_claim_is_split_off():
    claims = [claim(2, 0, 0, expiry=500), claim(0, 5, 5), claim(1, 9, 9), claim(3, 1, 1, expiry=2000)]
    own, teammates = split_allocations(claims, own_id=0, now_ms=600)
    assert own == claims[1]
    assert [c.agent_id for c in teammates] == [1, 3]


def test_simultaneous_picks_resolve_the_same_way_for_both_agents():
    cheap = claim(4, 50, 50, cost=20.0)
    dear = claim(1, 55, 50, cost=35.0)
    assert winning_claims(cheap, [dear]) == []
    assert winning_claims(dear, [cheap]) == [cheap]
    tie_low, tie_high = claim(1, 50, 50, cost=20.0), claim(2, 52, 50, cost=20.0)
    assert winning_claims(tie_low, [tie_high]) == [] and winning_claims(tie_high, [tie_low]) == [tie_low]


def test_claims_far_from_own_always_apply():
    own = claim(0, 0, 0, cost=1.0)
    far = claim(1, 100, 100, cost=99.0)
    assert winning_claims(own, [far]) == [far]
    assert winning_claims(None, [far]) == [far]


def test_thesis_filter_removes_frontiers_in_the_estimated_vicinity():
    frontiers = [frontier_at(10, 10), frontier_at(25, 10), frontier_at(40, 10)]
    claims = [claim(1, 10, 10, radius=10.0)]
    assert [f.goal_xy_m[0] for f in thesis_filter(frontiers, claims, 1.0)] == [25, 40]
    assert [f.goal_xy_m[0] for f in thesis_filter(frontiers, claims, 2.0)] == [40]
    assert len(thesis_filter(frontiers, claims, 0.0)) == 3


def test_claim_disks_and_gain_weight_cover_the_claimed_radius():
    spec = GridSpec(40, 40, 2.0, origin_xy_m=(-10.0, 0.0))
    disks = claim_disks([claim(1, 30.0, 40.0, radius=10.0)], spec)
    centre_rc = (20, 20)  # x = -10 + 20.5·2 = 31, y = 41: the cell holding (30, 40)
    assert disks[centre_rc]
    area_cells = np.count_nonzero(disks)
    assert area_cells == pytest.approx(np.pi * 25, rel=0.15)
    weight = gain_weight([claim(1, 30.0, 40.0, radius=10.0)], spec, discount=0.75)
    assert weight[centre_rc] == pytest.approx(0.25) and weight[0, 0] == 1.0
