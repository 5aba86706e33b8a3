"""Task models: each part's state transitions in a Score; a task includes its end state, not its start state."""

from __future__ import annotations

from dataclasses import dataclass

from .notation import Score, Symbol

State = Symbol | float  # a direction part's cell, or the torso's rotation in degrees


@dataclass(frozen=True)
class Task:
    """One transition of one part: from `before` (None for the initial state) to `state`, during [start, end].

    The task is to reach `state` by `end`; `before` is only where it starts from (the previous task's goal).
    """

    part: str
    before: State | None
    state: State
    start: float
    end: float

    @property
    def duration(self) -> float:
        """Seconds the transition takes."""
        return self.end - self.start


def _state(entry) -> State:
    """The state an entry reaches."""
    return entry.symbol if entry.symbol is not None else entry.rotation_deg


def part_tasks(score: Score, part: str) -> list[Task]:
    """The tasks of one part, in time order; the first reaches the part's initial state (before = None)."""
    tasks: list[Task] = []
    before: State | None = None
    for entry in score.parts.get(part, []):
        state = _state(entry)
        tasks.append(Task(part=part, before=before, state=state, start=entry.start, end=entry.end))
        before = state
    return tasks


def tasks(score: Score) -> dict[str, list[Task]]:
    """Every part's tasks, one list per part (parts keep their own timelines)."""
    return {part: part_tasks(score, part) for part in score.parts}


def timeline(score: Score) -> list[Task]:
    """All tasks of all parts ordered by when they end (ties: the score's part order)."""
    order = {part: i for i, part in enumerate(score.parts)}
    return sorted((t for ts in tasks(score).values() for t in ts), key=lambda t: (t.end, order[t.part]))
