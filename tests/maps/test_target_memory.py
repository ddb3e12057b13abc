"""The memory that gives up lane segments an agent keeps going back and forth between."""

from __future__ import annotations

from maps.target_memory import TargetMemory

A, B, C = (0, 0), (0, 33), (1, 5)


def test_a_sweep_that_moves_on_shuns_nothing():
    memory = TargetMemory()
    for step, target in enumerate([(0, k) for k in range(10)] + [(1, k) for k in range(10)]):
        memory.chose(target, step * 1_000)
        memory.chose(None, step * 1_000 + 500)  # a clean-up between lane steps
    assert memory.shunned(30_000) == frozenset()


def test_going_back_and_forth_between_two_segments_shuns_the_one_returned_to_twice_for_a_while():
    memory = TargetMemory(returns_to_shun=2, shun_ms=600_000)
    for step, target in enumerate([A, B, A, B]):
        memory.chose(target, step * 10_000)
    assert memory.shunned(30_000) == frozenset(), "each was chosen again once"
    memory.chose(A, 40_000)
    assert memory.shunned(40_000) == frozenset({A}), "A was left for B and chosen again twice"
    memory.chose(B, 50_000)
    memory.chose(C, 60_000)
    assert memory.shunned(60_000) == frozenset({A, B})
    assert memory.shunned(645_000) == frozenset({B}) and memory.shunned(650_000) == frozenset()


def test_returns_long_apart_are_forgotten():
    memory = TargetMemory(returns_to_shun=2, shun_ms=600_000)
    for step, target in enumerate([A, B, A, B]):
        memory.chose(target, step * 400_000)
    assert memory.shunned(1_300_000) == frozenset()


def test_going_back_and_forth_between_a_segment_and_a_clean_up_shuns_the_segment():
    memory = TargetMemory(returns_to_shun=2, shun_ms=600_000)
    for step in range(2):
        memory.chose(A, step * 4_800)
        memory.chose(None, step * 4_800 + 2_400)  # a pocket beside it, its goal seen before it is reached
    assert memory.shunned(9_600) == frozenset(), "A was chosen again once"
    memory.chose(A, 9_600)
    assert memory.shunned(9_600) == frozenset({A})


def test_one_return_after_a_clean_up_and_a_sweep_that_moves_on_after_one_shun_nothing():
    memory = TargetMemory(returns_to_shun=2)
    for step, target in enumerate([A, None, A, A, B, None, C]):
        memory.chose(target, step * 1_000)
    assert memory.shunned(7_000) == frozenset()


def test_the_front_is_the_lane_segment_chosen_last_whatever_was_chosen_since():
    memory = TargetMemory()
    assert memory.front is None, "nothing chosen yet"
    memory.chose(A, 0)
    memory.chose(B, 1_000)
    memory.chose(None, 2_000)  # a clean-up
    assert memory.front == B
