"""Motion dictionary: counts, merging of close paths, new paths for far ones, concurrent readers, learning from
captures, and the planner shaping segments through the most likely stored path."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from retarget.decode import KeyPoses
from retarget.dictionary import MotionDictionary, learn, mean_angle_deg, observe_score
from retarget.errors import InputError
from retarget.notation import Entry, Score, Symbol
from retarget.plan import plan
from retarget.limits import JointLimits
from test_plan import RUCKIG_PRECISION, assert_within_limits

FWD = Symbol("forward", "middle")
LEFT = Symbol("left", "middle")
UP = Symbol("place", "high")


def arc(a: np.ndarray, b: np.ndarray, via: np.ndarray, samples: int = 9) -> np.ndarray:
    """A path from a to b that bulges through `via` halfway (quadratic Bezier, normalised)."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    v = (1 - s) ** 2 * a + 2 * s * (1 - s) * (2 * via - 0.5 * (a + b)) + s ** 2 * b
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_close_paths_merge_with_running_mean_and_far_paths_add(tmp_path):
    with MotionDictionary(tmp_path / "d.sqlite", merge_deg=20.0) as book:
        a, b = FWD.vector(), LEFT.vector()
        base = arc(a, b, UP.vector())
        first = book.observe("right_forearm", FWD, LEFT, base)
        tilted = arc(a, b, np.array([0.0, 0.3, 1.0]) / np.hypot(0.3, 1.0))
        assert mean_angle_deg(base, tilted) < 20.0
        assert book.observe("right_forearm", FWD, LEFT, tilted) == first
        stored = book.paths("right_forearm", FWD, LEFT)
        assert len(stored) == 1 and stored[0].count == 2
        expected = (base + tilted) / 2
        assert np.allclose(stored[0].directions, expected / np.linalg.norm(expected, axis=1, keepdims=True))
        low = arc(a, b, Symbol("left_forward", "low").vector())
        assert mean_angle_deg(stored[0].directions, low) > 20.0
        other = book.observe("right_forearm", FWD, LEFT, low)
        assert other != first
        counts = [(p.id, p.count) for p in book.paths("right_forearm", FWD, LEFT)]
        assert counts == [(first, 2), (other, 1)]                 # most often seen first
        assert np.allclose(book.most_likely("right_forearm", FWD, LEFT), stored[0].directions)
        # the third observation near the low path makes the two equally likely; then the low one wins
        book.observe("right_forearm", FWD, LEFT, low)
        book.observe("right_forearm", FWD, LEFT, low)
        assert book.paths("right_forearm", FWD, LEFT)[0].id == other
        # transitions are kept apart by part and by direction of travel
        assert book.most_likely("left_forearm", FWD, LEFT) is None
        assert book.most_likely("right_forearm", LEFT, FWD) is None
        assert book.transitions() == [("right_forearm", "forward/middle", "left/middle", 2, 5)]


def test_file_is_sqlite_with_documented_schema_and_concurrent_readers(tmp_path):
    path = tmp_path / "d.sqlite"
    writer = MotionDictionary(path)
    writer.observe("head", UP, FWD, arc(UP.vector(), FWD.vector(), Symbol("forward", "high").vector()))
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert dict(raw.execute("SELECT key, value FROM meta"))["format"] == "retarget.dictionary"
    assert raw.execute("SELECT part, from_state, to_state, count FROM paths").fetchall() == [
        ("head", "place/high", "forward/middle", 1)]
    raw.close()
    # a writer holds an open transaction; two read-only readers still read the committed state
    writer._db.execute("BEGIN IMMEDIATE")
    writer._db.execute("UPDATE paths SET count = 99")
    readers = [MotionDictionary(path, readonly=True) for _ in range(2)]
    for reader in readers:
        assert [p.count for p in reader.paths("head", UP, FWD)] == [1]
    writer._db.execute("COMMIT")
    assert [p.count for p in readers[0].paths("head", UP, FWD)] == [99]
    with pytest.raises(InputError, match="read-only"):
        readers[1].observe("head", UP, FWD, np.tile(UP.vector(), (9, 1)))
    for reader in readers:
        reader.close()
    writer.close()


def test_bad_dictionary_files_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such motion dictionary"):
        MotionDictionary(tmp_path / "absent.sqlite", readonly=True)
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database at all, just text " * 20)
    with pytest.raises(InputError, match="not a motion dictionary"):
        MotionDictionary(junk, readonly=True)
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)").connection.commit()
    with pytest.raises(InputError, match="not a motion dictionary"):
        MotionDictionary(other, readonly=True)


def test_observe_score_stores_directions_between_key_frames(tmp_path):
    times = np.linspace(0.0, 2.0, 61)
    s = np.clip((times - 0.5) / 1.0, 0.0, 1.0)           # moves from forward to left between 0.5 s and 1.5 s
    path = arc(FWD.vector(), LEFT.vector(), UP.vector(), samples=len(times))
    track = path[np.round(s * (len(times) - 1)).astype(int)]
    score = Score(parts={"right_forearm": [Entry(0.0, 0.5, FWD), Entry(0.5, 1.5, LEFT)]})
    with MotionDictionary(tmp_path / "d.sqlite") as book:
        assert observe_score(book, score, times, {"right_forearm": track},
                             {"right_forearm": np.ones(len(times))}) == 1
        stored = book.most_likely("right_forearm", FWD, LEFT)
        assert stored.shape == (book.samples, 3)
        assert mean_angle_deg(stored, arc(FWD.vector(), LEFT.vector(), UP.vector(), book.samples)) < 3.0


def test_learn_from_real_captures(tmp_path, shared_data):
    from retarget.io import read_capture
    captures = sorted((shared_data / "labanotationsuite" / "kinect").glob("*.csv"))
    assert len(captures) == 4
    book = learn([read_capture(c) for c in captures[:2]], tmp_path / "d.sqlite")
    transitions = book.transitions()
    assert transitions and {t[0] for t in transitions} >= {"right_forearm", "left_forearm"}
    seen = sum(t[4] for t in transitions)
    book.close()
    # learning the same captures again only raises counts: every path is close to itself
    again = learn([read_capture(c) for c in captures[:2]], tmp_path / "d.sqlite")
    assert [(t[:4], t[4]) for t in again.transitions()] == [(t[:4], 2 * t[4]) for t in transitions]
    assert sum(t[4] for t in again.transitions()) == 2 * seen
    again.close()


def direction_decoder(targets, warm, reference):
    """A toy robot whose three joints are the right forearm's direction components."""
    return np.asarray(targets["right_forearm"], float)


def forearm_keyposes(times, symbols) -> KeyPoses:
    """Key poses of the toy robot reaching each symbol's cell centre."""
    q = np.array([s.vector() for s in symbols])
    parts = [{"right_forearm": {"target": [s.direction.value, s.level.value]}} for s in symbols]
    return KeyPoses("toy", ["x", "y", "z"], times, q, parts)


def test_planner_follows_the_most_likely_stored_path(tmp_path):
    limits = JointLimits(["x", "y", "z"], -np.full(3, 1.2), np.full(3, 1.2), np.full(3, 3.0), np.full(3, 8.0),
                         np.full(3, 80.0))
    keyposes = forearm_keyposes([0.0, 4.0, 8.0], [FWD, LEFT, FWD])
    with MotionDictionary(tmp_path / "d.sqlite") as book:
        book.observe("right_forearm", FWD, LEFT, arc(FWD.vector(), LEFT.vector(), UP.vector(), book.samples))
    with MotionDictionary(tmp_path / "d.sqlite", readonly=True) as book:
        guided = plan(keyposes, limits, dictionary=book, decoder=direction_decoder)
    plain = plan(keyposes, limits)
    assert guided.guided == [0]                    # only FWD -> LEFT has a stored path
    assert guided.stretches == [] and np.allclose(guided.key_times, keyposes.times)
    traj = guided.trajectory
    mid = int(np.argmin(np.abs(traj.times - 2.0)))
    assert traj.q[mid, 2] > 0.9                    # halfway the forearm points up, as the stored path does
    assert plain.trajectory.q[mid, 2] == pytest.approx(0.0, abs=1e-9)   # the direct move stays level
    for t, qk in zip(keyposes.times, keyposes.q):  # key poses still reached at the score's times
        i = int(np.argmin(np.abs(traj.times - t)))
        assert np.allclose(traj.q[i], qk, atol=RUCKIG_PRECISION)
    # the unguided segment (LEFT -> FWD) is plain Ruckig
    later = traj.times >= 4.0 - 1e-9
    assert np.allclose(traj.q[later], plain.trajectory.q[later], atol=2 * RUCKIG_PRECISION)
    assert_within_limits(traj, limits)


def test_concurrent_learners_do_not_lose_counts(tmp_path):
    import threading

    path = tmp_path / "d.sqlite"
    MotionDictionary(path).close()
    observed = arc(FWD.vector(), LEFT.vector(), UP.vector())

    def learner() -> None:
        with MotionDictionary(path) as book:
            for _ in range(15):
                book.observe("right_forearm", FWD, LEFT, observed)

    threads = [threading.Thread(target=learner) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    with MotionDictionary(path, readonly=True) as book:
        assert [p.count for p in book.paths("right_forearm", FWD, LEFT)] == [45]
