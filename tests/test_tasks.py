"""Transitions and per-time targets: a transition includes its end state and not its start state."""

from __future__ import annotations

from retarget.notation import Entry, Score, Symbol
import numpy as np

from retarget.tasks import Transition, part_transitions, targets_at, timeline, transitions

LOW, FWD, UP = Symbol("place", "low"), Symbol("forward", "middle"), Symbol("place", "high")


def score() -> Score:
    return Score(parts={
        "right_upper_arm": [Entry(0.0, 0.0, LOW), Entry(0.5, 1.0, FWD), Entry(1.5, 2.0, UP)],
        "torso": [Entry(0.0, 0.0, rotation_deg=0.0), Entry(0.2, 0.8, rotation_deg=30.0)],
    })


def test_each_transition_ends_in_its_state():
    arm = part_transitions(score(), "right_upper_arm")
    assert arm == [Transition("right_upper_arm", None, LOW, 0.0, 0.0), Transition("right_upper_arm", LOW, FWD, 0.5, 1.0),
                   Transition("right_upper_arm", FWD, UP, 1.5, 2.0)]
    # a transition includes its end state, not its start state: each state is the goal of exactly one transition
    assert [t.state for t in arm] == [LOW, FWD, UP]
    assert [t.before for t in arm[1:]] == [t.state for t in arm[:-1]]
    assert arm[1].duration == 0.5


def test_rotation_parts_have_degree_states():
    torso = part_transitions(score(), "torso")
    assert [(t.before, t.state) for t in torso] == [(None, 0.0), (0.0, 30.0)]


def test_transitions_per_part_and_timeline():
    per_part = transitions(score())
    assert set(per_part) == {"right_upper_arm", "torso"}
    ordered = timeline(score())
    assert [(t.part, t.end) for t in ordered] == [("right_upper_arm", 0.0), ("torso", 0.0), ("torso", 0.8),
                                                  ("right_upper_arm", 1.0), ("right_upper_arm", 2.0)]
    assert part_transitions(score(), "head") == []


def test_targets_at_ties_missing_parts_to_their_neighbours_and_holds_the_torso():
    sc = score()
    early = targets_at(sc, ["right_upper_arm", "right_forearm", "right_hand"], 0.1)
    assert early.own == {"right_upper_arm": LOW}
    # the forearm and hand the score leaves empty follow the upper arm (hand -> forearm -> upper arm)
    assert np.allclose(early.directions["right_hand"], LOW.vector())
    assert np.allclose(early.directions["right_forearm"], LOW.vector())
    assert early.yaw == 0.0   # the torso's first state (0 degrees) until its next is reached at 0.8 s
    late = targets_at(sc, ["right_upper_arm", "left_upper_arm"], 1.2)
    assert late.own == {"right_upper_arm": FWD} and "left_upper_arm" not in late.directions
    assert np.isclose(late.yaw, np.radians(30.0))


def test_a_part_in_motion_is_between_its_states_never_held_at_the_previous_one():
    """At 0.75 s the upper arm is half way (in time) from place low to forward: a minimum-jerk share of 0.5 puts
    it on the great circle half way, 45 degrees from each; the torso turns likewise."""
    sc = score()
    mid = targets_at(sc, ["right_upper_arm"], 0.75)
    assert "right_upper_arm" not in mid.own and mid.moving == ["right_upper_arm", "torso"]
    d = mid.directions["right_upper_arm"]
    assert np.isclose(np.linalg.norm(d), 1.0)
    assert np.isclose(np.degrees(np.arccos(d @ LOW.vector())), 45.0)
    assert np.isclose(np.degrees(np.arccos(d @ FWD.vector())), 45.0)
    early = targets_at(sc, ["right_upper_arm"], 0.6)   # a fifth of the time: minimum jerk has done 5.8 %
    assert np.isclose(np.degrees(np.arccos(early.directions["right_upper_arm"] @ LOW.vector())), 90.0 * 0.05792)
    turning = targets_at(sc, [], 0.5)                     # the torso half way through its 0.2-0.8 s turn
    assert turning.moving == ["torso"] and np.isclose(np.degrees(turning.yaw), 15.0)


def test_instant_entries_move_over_the_whole_gap_and_repeated_states_hold():
    """LabanEditor-style entries (start == end): the part moves from the previous state's end to the next's."""
    sc = Score(parts={"left_forearm": [Entry(0.0, 0.0, LOW), Entry(1.0, 1.0, FWD), Entry(2.0, 2.0, FWD)]})
    assert targets_at(sc, ["left_forearm"], 0.5).moving == ["left_forearm"]
    held = targets_at(sc, ["left_forearm"], 1.5)
    assert held.moving == [] and held.own == {"left_forearm": FWD}


def test_opposite_states_pass_through_the_front():
    sc = Score(parts={"left_forearm": [Entry(0.0, 0.0, LOW), Entry(0.0, 1.0, UP)]})
    d = targets_at(sc, ["left_forearm"], 0.5).directions["left_forearm"]
    assert np.allclose(d, [1.0, 0.0, 0.0], atol=1e-9)
