"""Task models: each part's transitions; a task includes its end state and not its start state."""

from __future__ import annotations

from retarget.notation import Entry, Score, Symbol
from retarget.tasks import Task, part_tasks, tasks, timeline

LOW, FWD, UP = Symbol("place", "low"), Symbol("forward", "middle"), Symbol("place", "high")


def score() -> Score:
    return Score(parts={
        "right_upper_arm": [Entry(0.0, 0.0, LOW), Entry(0.5, 1.0, FWD), Entry(1.5, 2.0, UP)],
        "torso": [Entry(0.0, 0.0, rotation_deg=0.0), Entry(0.2, 0.8, rotation_deg=30.0)],
    })


def test_each_transition_is_a_task_ending_in_its_state():
    arm = part_tasks(score(), "right_upper_arm")
    assert arm == [Task("right_upper_arm", None, LOW, 0.0, 0.0), Task("right_upper_arm", LOW, FWD, 0.5, 1.0),
                   Task("right_upper_arm", FWD, UP, 1.5, 2.0)]
    # the task includes its end state, not its start state: each state is the goal of exactly one task
    assert [t.state for t in arm] == [LOW, FWD, UP]
    assert [t.before for t in arm[1:]] == [t.state for t in arm[:-1]]
    assert arm[1].duration == 0.5


def test_rotation_parts_have_degree_states():
    torso = part_tasks(score(), "torso")
    assert [(t.before, t.state) for t in torso] == [(None, 0.0), (0.0, 30.0)]


def test_tasks_per_part_and_timeline():
    per_part = tasks(score())
    assert set(per_part) == {"right_upper_arm", "torso"}
    ordered = timeline(score())
    assert [(t.part, t.end) for t in ordered] == [("right_upper_arm", 0.0), ("torso", 0.0), ("torso", 0.8),
                                                  ("right_upper_arm", 1.0), ("right_upper_arm", 2.0)]
    assert part_tasks(score(), "head") == []
