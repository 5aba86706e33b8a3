"""A score as what each part must do: its transitions, and the targets of every part at a time.

A Transition is one part's state change (the word Task is kept for cost terms, as in pink, mink and placo). A
transition includes its end state, not its start state, so every state is the goal of exactly one transition.
`targets_at` is what the decoder solves at a key time and the planner at a via pose: each part's own state, and
for a part the score leaves empty (a robot with more segments than the score has columns) its neighbour's,
hand -> forearm -> upper arm (concatenation: the hand follows the forearm).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .notation import Score, Symbol

State = Symbol | float  # a direction part's cell, or the torso's rotation in degrees

# A part the score lacks takes its neighbour's direction: hand -> forearm -> upper arm.
NEIGHBOUR = {"right_hand": "right_forearm", "left_hand": "left_forearm",
             "right_forearm": "right_upper_arm", "left_forearm": "left_upper_arm"}


@dataclass(frozen=True)
class Transition:
    """One transition of one part: from `before` (None for the initial state) to `state`, during [start, end].

    The goal is to reach `state` by `end`; `before` is only where it starts from (the previous goal).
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


@dataclass
class Targets:
    """What every part is to do at one time.

    directions: part -> unit body-frame direction (own states and neighbour ties); own: part -> the score's own
    symbol (what the pose is checked against); yaw: the torso's turn in radians (+ = left).
    """

    directions: dict[str, np.ndarray]
    own: dict[str, Symbol]
    yaw: float


def _state(entry) -> State:
    """The state an entry reaches."""
    return entry.symbol if entry.symbol is not None else entry.rotation_deg


def part_transitions(score: Score, part: str) -> list[Transition]:
    """The transitions of one part, in time order; the first reaches the part's initial state (before = None)."""
    out: list[Transition] = []
    before: State | None = None
    for entry in score.parts.get(part, []):
        state = _state(entry)
        out.append(Transition(part=part, before=before, state=state, start=entry.start, end=entry.end))
        before = state
    return out


def transitions(score: Score) -> dict[str, list[Transition]]:
    """Every part's transitions, one list per part (parts keep their own timelines)."""
    return {part: part_transitions(score, part) for part in score.parts}


def timeline(score: Score) -> list[Transition]:
    """All transitions of all parts ordered by when they end (ties: the score's part order)."""
    order = {part: i for i, part in enumerate(score.parts)}
    return sorted((t for ts in transitions(score).values() for t in ts), key=lambda t: (t.end, order[t.part]))


def tie_to_neighbours(directions: dict[str, np.ndarray], parts: Iterable[str]) -> dict[str, np.ndarray]:
    """`directions` with every part of `parts` that has none taking its nearest neighbour's that has one."""
    out = dict(directions)
    for part in parts:
        tied = part
        while tied not in directions and tied in NEIGHBOUR:
            tied = NEIGHBOUR[tied]
        if part not in out and tied in directions:
            out[part] = directions[tied]
    return out


def targets_at(score: Score, parts: Iterable[str], t: float) -> Targets:
    """The targets at time t of the given (robot) parts: each part's latest state reached by t, the neighbour
    ties, and the torso's rotation (rest, 0, until the score turns it: so nothing else, e.g. collision avoidance,
    twists it)."""
    parts = list(parts)
    own: dict[str, Symbol] = {}
    for part in parts:
        entry = score.state_at(part, t)
        if entry is not None and entry.symbol is not None:
            own[part] = entry.symbol
    torso = score.state_at("torso", t)
    yaw = np.radians(torso.rotation_deg) if torso is not None and torso.rotation_deg is not None else 0.0
    return Targets(tie_to_neighbours({p: s.vector() for p, s in own.items()}, parts), own, float(yaw))
