"""A score as what each part must do: its transitions, and the targets of every part at a time.

A Transition is one part's state change (the word Task is kept for cost terms, as in pink, mink and placo). A
transition includes its end state, not its start state, so every state is the goal of exactly one transition.
`targets_at` is what the decoder solves at a key time and the planner at a via pose. Each part keeps its own
timeline: at another part's key time, a part that holds a state is at it, and a part in the middle of a
movement is between its states, at the fraction of its own movement that a minimum-jerk profile gives
(s = 10 u^3 - 15 u^4 + 6 u^5 of the elapsed share u: the bell-shaped speed of human point-to-point reaching),
along the great circle between the two cells' centres, never held at its previous state. A part the score leaves
empty (a robot with more segments than the score has columns) takes its neighbour's direction, hand -> forearm
-> upper arm (concatenation: the hand follows the forearm).

A part moves during an entry's [start, end] (it leaves the previous state at start and reaches this one at end);
where a score gives start == end (LabanEditor's scores mark instants), it moves over the whole gap from the
previous state's end. A state equal to the previous one is a hold, not a movement.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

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

    directions: part -> unit body-frame direction (states, in-between directions of moving parts, neighbour
    ties); own: part -> the symbol of a state the part is at (what the pose is checked against; a moving part has
    none); moving: the parts between two states (the torso too); yaw: the torso's turn in radians (+ = left).
    """

    directions: dict[str, np.ndarray]
    own: dict[str, Symbol]
    yaw: float
    moving: list[str] = field(default_factory=list)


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


def minimum_jerk(u: float) -> float:
    """The share of a minimum-jerk movement done at the share u of its time: 10 u^3 - 15 u^4 + 6 u^5."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def great_circle(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """The unit direction at share s of the great circle from unit a to unit b (slerp). Opposite directions
    (place high to place low) have no single great circle: the way goes through the forward side."""
    cos = float(np.clip(a @ b, -1.0, 1.0))
    if cos < -1.0 + 1e-9:
        side = np.array([1.0, 0.0, 0.0]) - a[0] * a
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([0.0, 1.0, 0.0])
        return great_circle(a, side, 2 * s) if s < 0.5 else great_circle(side, b, 2 * s - 1)
    angle = np.arccos(cos)
    if angle < 1e-9:
        return a.copy()
    return (np.sin((1.0 - s) * angle) * a + np.sin(s * angle) * b) / np.sin(angle)


def _movement(entries: list, t: float) -> tuple[object, object, float] | None:
    """(previous entry, next entry, share of the movement done) where the part is moving at t, else None."""
    for k in range(1, len(entries)):
        prev, nxt = entries[k - 1], entries[k]
        if t >= nxt.end - 1e-9:
            continue
        begin = nxt.start if nxt.start < nxt.end - 1e-9 else prev.end
        if begin + 1e-9 < t and _state(nxt) != _state(prev):
            return prev, nxt, minimum_jerk((t - begin) / (nxt.end - begin))
        return None
    return None


def targets_at(score: Score, parts: Iterable[str], t: float, in_between: bool = True) -> Targets:
    """The targets at time t of the given (robot) parts: each part's state, or where it is moving the direction
    between its states at that share of its movement (see the module docstring); the neighbour ties; and the
    torso's rotation (rest, 0, until the score turns it: so nothing else, e.g. collision avoidance, twists it),
    turning like a moving part. in_between=False: every part at its latest state reached by t (the paper's
    whole-body key poses, where a moving part is held at its previous state)."""
    parts = list(parts)
    own: dict[str, Symbol] = {}
    directions: dict[str, np.ndarray] = {}
    moving: list[str] = []
    for part in parts:
        entries = [e for e in score.parts.get(part, []) if e.symbol is not None]
        between = _movement(entries, t) if in_between else None
        if between is not None:
            prev, nxt, s = between
            directions[part] = great_circle(prev.symbol.vector(), nxt.symbol.vector(), s)
            moving.append(part)
            continue
        entry = score.state_at(part, t)
        if entry is not None and entry.symbol is not None:
            own[part] = entry.symbol
            directions[part] = entry.symbol.vector()
    yaw = 0.0
    turns = [e for e in score.parts.get("torso", []) if e.rotation_deg is not None]
    between = _movement(turns, t) if in_between else None
    if between is not None:
        prev, nxt, s = between
        yaw = np.radians((1.0 - s) * prev.rotation_deg + s * nxt.rotation_deg)
        moving.append("torso")
    else:
        torso = score.state_at("torso", t)
        if torso is not None and torso.rotation_deg is not None:
            yaw = np.radians(torso.rotation_deg)
    return Targets(tie_to_neighbours(directions, parts), own, float(yaw), moving)
