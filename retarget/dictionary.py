"""The motion dictionary: per body part and observed transition, the direction paths seen between key frames.

As in the paper's dictionary construction: for each part and each transition (from-state, to-state) between
two consecutive key frames, the part's body-frame direction is resampled at `samples` equal time fractions
from 0 (the from-state's key frame) to 1 (the to-state's). An observation within `merge_deg` (mean angle over
the samples) of a stored path of the same transition updates that path (running mean, count + 1); otherwise
it is stored as a new path with count 1. The planner follows the most often seen path.

Stored in SQLite (one file). Schema, format "retarget.dictionary" version 1:

    meta(key TEXT PRIMARY KEY, value TEXT NOT NULL)
        format = "retarget.dictionary", version = "1", samples = "<S>", merge_deg = "<degrees>"
    paths(id INTEGER PRIMARY KEY,
          part TEXT NOT NULL,          -- canonical part name, e.g. "right_forearm"
          from_state TEXT NOT NULL,    -- "<direction>/<level>", e.g. "right/middle", "place/high"
          to_state TEXT NOT NULL,
          count INTEGER NOT NULL,      -- observations this path is the mean of
          directions TEXT NOT NULL)    -- JSON [[x, y, z] * S]: unit vectors, body frame (x fwd, y left, z up)
    INDEX paths_by_transition ON paths(part, from_state, to_state)

The file is in WAL mode: readers never block on a writer and never see half of its transaction; lookups
open it read-only, so any number of planners can read one dictionary while `learn` adds to it.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from .errors import InputError
from .files import open_sqlite
from .motion import Motion
from .notation import SEGMENTS, Direction, Level, Score, Symbol
from .observe import encode
from .observe.directions import part_tracks

logger = logging.getLogger(__name__)

FORMAT = "retarget.dictionary"
VERSION = 1
SAMPLES = 9
MERGE_DEG = 20.0

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS paths (
    id INTEGER PRIMARY KEY,
    part TEXT NOT NULL,
    from_state TEXT NOT NULL,
    to_state TEXT NOT NULL,
    count INTEGER NOT NULL,
    directions TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS paths_by_transition ON paths (part, from_state, to_state);
"""


@dataclass
class StoredPath:
    """One stored path of a transition: its row id, how often it was seen, directions [S, 3]."""

    id: int
    count: int
    directions: np.ndarray


def _state(symbol: Symbol) -> str:
    """The stored spelling of a state."""
    return f"{symbol.direction.value}/{symbol.level.value}"


def _symbol(state: str) -> Symbol:
    """A state from its stored spelling ("right/middle")."""
    direction, _, level = state.partition("/")
    return Symbol(Direction(direction), Level(level))


def _unit_rows(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length."""
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def mean_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Mean angle between corresponding unit directions of two paths (the merge distance)."""
    cos = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    return float(np.degrees(np.mean(np.arccos(cos))))


class MotionDictionary:
    """A motion dictionary in an SQLite file; open read-only for lookups, read-write for learning."""

    def __init__(self, path: str | Path, readonly: bool = False, samples: int = SAMPLES,
                 merge_deg: float = MERGE_DEG) -> None:
        self.path = Path(path)
        self.readonly = readonly
        # autocommit mode: observe() takes the write lock itself (BEGIN IMMEDIATE) for its read-modify-write
        self._db, meta = open_sqlite(self.path, _SCHEMA, {"format": FORMAT, "version": str(VERSION),
                                                          "samples": str(int(samples)),
                                                          "merge_deg": repr(float(merge_deg))},
                                     readonly, "motion dictionary", "no such motion dictionary")
        if meta.get("format") != FORMAT:
            raise InputError("not a motion dictionary (no retarget.dictionary format tag)", path=self.path)
        if meta.get("version") != str(VERSION):
            raise InputError(f"unsupported motion dictionary version {meta.get('version')} (this is {VERSION})",
                             path=self.path)
        self.samples = int(meta["samples"])
        self.merge_deg = float(meta["merge_deg"])

    def __enter__(self) -> "MotionDictionary":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def paths(self, part: str, from_state: Symbol, to_state: Symbol) -> list[StoredPath]:
        """Stored paths of one transition, most often seen first."""
        rows = self._db.execute(
            "SELECT id, count, directions FROM paths WHERE part = ? AND from_state = ? AND to_state = ? "
            "ORDER BY count DESC, id", (part, _state(from_state), _state(to_state))).fetchall()
        return [StoredPath(int(i), int(c), np.array(json.loads(d), dtype=float)) for i, c, d in rows]

    def most_likely(self, part: str, from_state: Symbol, to_state: Symbol) -> np.ndarray | None:
        """Directions [S, 3] of the most often seen path of a transition, None if none was observed."""
        stored = self.paths(part, from_state, to_state)
        return stored[0].directions if stored else None

    def transitions(self) -> list[tuple[str, str, str, int, int]]:
        """(part, from, to, paths, observations) for every stored transition."""
        return [(p, a, b, int(n), int(c)) for p, a, b, n, c in self._db.execute(
            "SELECT part, from_state, to_state, COUNT(*), SUM(count) FROM paths "
            "GROUP BY part, from_state, to_state ORDER BY part, from_state, to_state")]

    def observe(self, part: str, from_state: Symbol, to_state: Symbol, directions: np.ndarray) -> int:
        """Add one observed path: merge it into the closest stored path within merge_deg, else store it; its id."""
        return self.merge([ObservedPath(part, from_state, to_state, np.asarray(directions, dtype=float))])[0]

    def merge(self, observed: Iterable["ObservedPath"]) -> list[int]:
        """Add observed paths in order, all in one transaction (all or none of them are stored); their row ids.

        The reduce step of learning a corpus in parallel: workers find the paths of their takes (observed_paths),
        one process merges them here, in a fixed order, so the result does not depend on which worker was first.
        """
        if self.readonly:
            raise InputError("motion dictionary opened read-only", path=self.path)
        checked = [(o, self._checked(o.directions)) for o in observed]   # every path checked before any is stored
        self._db.execute("BEGIN IMMEDIATE")   # another learner cannot change the paths between read and write
        try:
            rows = [self._add(o.part, o.from_state, o.to_state, d) for o, d in checked]
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")
        return rows

    def _checked(self, directions: np.ndarray) -> np.ndarray:
        """A path's directions as unit rows; ValueError unless they are `samples` finite non-zero vectors."""
        d = np.asarray(directions, dtype=float)
        if d.shape != (self.samples, 3) or not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) < 1e-9):
            raise ValueError(f"a path must be {self.samples} finite non-zero directions, got shape {d.shape}")
        return _unit_rows(d)

    def _add(self, part: str, from_state: Symbol, to_state: Symbol, d: np.ndarray) -> int:
        """Merge one checked path into the closest stored one within merge_deg, else store it (in a transaction)."""
        stored = self.paths(part, from_state, to_state)
        distances = [mean_angle_deg(s.directions, d) for s in stored]
        if distances and min(distances) <= self.merge_deg:
            best = stored[int(np.argmin(distances))]
            mean = _unit_rows((best.count * best.directions + d) / (best.count + 1))
            self._db.execute("UPDATE paths SET count = ?, directions = ? WHERE id = ?",
                             (best.count + 1, json.dumps(mean.tolist()), best.id))
            return best.id
        return int(self._db.execute(
            "INSERT INTO paths (part, from_state, to_state, count, directions) VALUES (?, ?, ?, 1, ?)",
            (part, _state(from_state), _state(to_state), json.dumps(d.tolist()))).lastrowid)


@dataclass
class ObservedPath:
    """One transition of one part as a capture showed it: the map step's output, plain data that pickles to and
    from a worker. directions: [S, 3] body-frame directions at S equal time fractions of the transition."""

    part: str
    from_state: Symbol
    to_state: Symbol
    directions: np.ndarray


def resample_path(times: np.ndarray, directions: np.ndarray, valid: np.ndarray, t0: float, t1: float,
                  samples: int) -> np.ndarray | None:
    """A part's directions at `samples` equal time fractions of [t0, t1], from its valid frames; None if too few."""
    ok = valid & np.all(np.isfinite(directions), axis=1)
    inside = ok & (times >= t0 - 0.1) & (times <= t1 + 0.1)
    if t1 <= t0 or np.count_nonzero(inside) < 2:
        return None
    grid = np.linspace(t0, t1, samples)
    v = np.stack([np.interp(grid, times[ok], directions[ok, i]) for i in range(3)], axis=1)
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return None if np.any(norm < 1e-6) else v / norm


def observed_paths(score: Score, times: np.ndarray, directions: dict[str, np.ndarray],
                   confidence: dict[str, np.ndarray], samples: int = SAMPLES) -> list[ObservedPath]:
    """Every transition of a score's direction parts, with the observed directions between its key frames."""
    found = []
    for part in SEGMENTS:
        entries = [e for e in score.parts.get(part, []) if e.symbol is not None]
        if part not in directions:
            continue
        valid = confidence.get(part, np.ones(len(times))) > 0
        for before, after in zip(entries, entries[1:]):
            path = resample_path(times, directions[part], valid, before.end, after.end, samples)
            if path is None:
                logger.info("%s: no valid frames between %.2f s and %.2f s; transition skipped",
                            part, before.end, after.end)
                continue
            found.append(ObservedPath(part, before.symbol, after.symbol, path))
    return found


def paths_to_json(paths: Iterable[ObservedPath]) -> str:
    """Observed paths as JSON text [[part, from, to, [[x, y, z] * S]], ...], states spelled as stored."""
    return json.dumps([[p.part, _state(p.from_state), _state(p.to_state), np.asarray(p.directions).tolist()]
                       for p in paths])


def paths_from_json(text: str) -> list[ObservedPath]:
    """Observed paths back from `paths_to_json`'s text."""
    return [ObservedPath(part, _symbol(a), _symbol(b), np.array(d, dtype=float)) for part, a, b, d in json.loads(text)]


def observe_score(dictionary: MotionDictionary, score: Score, times: np.ndarray,
                  directions: dict[str, np.ndarray], confidence: dict[str, np.ndarray]) -> int:
    """Add every transition of a score's direction parts, with the observed directions between its key frames."""
    return len(dictionary.merge(observed_paths(score, times, directions, confidence, dictionary.samples)))


def learn(captures: Iterable[Motion], dictionary: MotionDictionary | str | Path,
          method: str = "paper") -> MotionDictionary:
    """Encode each capture and add its observed transitions to the dictionary (created if it is a new file).

    Every capture is encoded before the dictionary is opened, so a bad capture leaves it untouched.
    """
    observed = [(motion, part_tracks(motion), encode(motion, method=method)) for motion in captures]
    book = dictionary if isinstance(dictionary, MotionDictionary) else MotionDictionary(dictionary)
    for motion, tracks, score in observed:
        added = observe_score(book, score, tracks.times, tracks.directions, tracks.confidence)
        logger.info("%s: %d transitions observed", motion.source or "capture", added)
    return book
