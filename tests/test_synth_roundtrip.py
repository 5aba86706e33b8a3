"""The simulated performer as ground truth: random scores -> Kinect captures -> encode gives the score back."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from retarget.io import kinect_csv, read_capture
from retarget.motion import KINECT_JOINTS
from retarget.notation import PARTS, Direction, Entry, Score, Symbol, angle_deg
from retarget.observe import encode
from retarget.synth import LENGTHS, agreement, minimum_jerk, random_score, synthesize

FRAME = 1.0 / 30.0
seeds = st.integers(min_value=0, max_value=2**31 - 1)


def roundtrip(seed: int, noise_mm: float, drop: float, inferred: float = 0.01):
    """(truth, encoded, agreement) for one random score."""
    truth = random_score(np.random.default_rng(seed))
    motion = synthesize(truth, noise_mm=noise_mm, drop=drop, inferred=inferred, seed=seed)
    observed = encode(motion)
    return truth, observed, agreement(truth, observed)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds)
def test_noise_free_roundtrip_is_exact(seed):
    # dropped frames but no position noise: every state, every time (inferred episodes are left out here:
    # two overlapping ones can hide a whole movement, whose timing is then a guess)
    truth, observed, ag = roundtrip(seed, noise_mm=0.0, drop=0.05, inferred=0.0)
    for part in PARTS:
        assert observed.states(part) == truth.states(part), part
    # within 2 frames (measured over 1500 random scores: share within 2 frames at least 0.965, largest error
    # 2.3 frames where the torso turns at the same time and the lightly smoothed body frame bends the arm's
    # track); merging near-simultaneous key frames (0.05 s) moves some towards their mean (largest 2.3 too)
    motion = synthesize(truth, noise_mm=0.0, drop=0.05, inferred=0.0, seed=seed)
    unmerged = agreement(truth, encode(motion, merge=0.0))
    assert np.mean(unmerged.time_errors <= 2 * FRAME) >= 0.95
    assert unmerged.time_errors.max() <= 2.5 * FRAME
    assert ag.time_errors.max() <= 2.5 * FRAME


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds)
def test_one_centimetre_roundtrip_per_score(seed):
    # measured over 1500 random scores: fraction at least 0.85 (one score, whose head's small turns back and
    # forth hide in the noise; the next lowest 0.91), median error at most 0.99 frame
    _, _, ag = roundtrip(seed, noise_mm=10.0, drop=0.03)
    assert ag.fraction >= 0.8
    assert np.median(ag.time_errors) <= 1.25 * FRAME


def many_roundtrips(noise_mm: float, scores: int = 40) -> tuple[float, np.ndarray]:
    """States given back (share) and key-frame errors (frames) over the first `scores` seeds."""
    matched = states = observed = 0
    errors = []
    for seed in range(scores):
        _, _, ag = roundtrip(seed, noise_mm=noise_mm, drop=0.03)
        matched, states, observed = matched + ag.matched, states + ag.states, observed + ag.observed
        errors.append(ag.time_errors[1:] / FRAME)  # the first state of each part is at 0 by construction
    return matched / max(states, observed), np.concatenate(errors)


def test_one_centimetre_roundtrip_over_many_scores():
    """The issue's criterion over 40 scores at 1 cm per coordinate: >= 99% of states back; key-frame times."""
    share, errors = many_roundtrips(10.0)
    assert share >= 0.99  # measured 99.7%
    # at 1 cm per coordinate a hand (17 cm) or the head (15 cm) is ~5 degrees noisy per frame: even the
    # Cramer-Rao bound of each segment's own track allows only ~91% within 2 frames (problems/roundtrip.py
    # --bound); measured here: median 0.77 frame, 86.5% within 2 frames
    assert np.median(errors) <= 0.85
    assert np.mean(errors <= 2.0) >= 0.85


def test_one_centimetre_rms_roundtrip_over_many_scores():
    """1 cm of 3-D RMS noise (5.8 mm per coordinate) over 40 scores: every state back, most within 2 frames."""
    share, errors = many_roundtrips(5.8)
    assert share >= 0.995  # measured 100%
    # measured: median 0.45 frame, 96.4% within 2 frames (the bound over 100 scores: 98.2% for the segments)
    assert np.median(errors) <= 0.5
    assert np.mean(errors <= 2.0) >= 0.95


def test_random_scores_are_plausible():
    for seed in range(30):
        score = random_score(np.random.default_rng(seed), beats=10)
        assert set(score.parts) == set(PARTS)
        for part in PARTS:
            entries = score.parts[part]
            assert entries[0].start == entries[0].end == 0.0
            states = score.states(part)
            assert all(a != b for a, b in zip(states, states[1:]))
            assert all(e.start < e.end for e in entries[1:])
            assert all(b.start > a.end for a, b in zip(entries, entries[1:]))
            if part == "torso":
                assert all(abs(r) <= 30.0 for r in states)
                continue
            assert all(angle_deg(a.vector(), b.vector()) <= 120.0 for a, b in zip(states, states[1:]))
            if part == "head":  # a gaze a person holds: never up, behind or fully sideways
                assert all(s.level.value in ("middle", "low") and "forward" in s.direction.value
                           for s in states)
            if part == "right_upper_arm":
                assert not any(s.direction in (Direction.LEFT, Direction.LEFT_BACKWARD) for s in states)


def test_synthetic_capture_is_kinect_like(tmp_path):
    truth = Score(parts={"right_upper_arm": [Entry(0, 0, Symbol("place", "low")),
                                             Entry(0.5, 1.3, Symbol("right", "middle"))]})
    motion = synthesize(truth, noise_mm=0.0, drop=0.1, seed=4)
    assert motion.joints == list(KINECT_JOINTS)
    j = {name: motion.joint(name)[0] for name in KINECT_JOINTS}
    assert j["shoulder_right"][0] > 0 > j["shoulder_left"][0]          # right shoulder at +x
    assert j["head"][1] > j["spine_base"][1]                             # y up
    assert 2.3 < j["spine_mid"][2] < 2.7                                 # ~2.5 m from the camera
    assert j["foot_left"][2] < j["ankle_left"][2]                        # toes towards the camera (-z)
    # dropped frames leave gaps of whole frame periods in the timestamps
    steps = np.diff(motion.times) / FRAME
    assert np.allclose(steps, np.round(steps), atol=0.01) and steps.max() >= 2
    assert 0.8 < len(motion.times) / (round(motion.times[-1] / FRAME) + 1) < 0.97
    # segment lengths are constant and human
    ua = np.linalg.norm(motion.joint("elbow_right") - motion.joint("shoulder_right"), axis=1)
    assert np.allclose(ua, LENGTHS["upper_arm"])
    path = tmp_path / "capture.csv"
    kinect_csv.write(motion, path)
    back = read_capture(path)
    assert back.n_frames == motion.n_frames
    assert back.times == pytest.approx(motion.times, abs=1e-7)
    assert back.meta["dropped_frames"]["count"] > 0
    assert set(np.unique(back.confidence)) <= {0.5, 1.0}


def test_movement_has_a_bell_shaped_speed_profile():
    truth = Score(parts={"left_forearm": [Entry(0, 0, Symbol("place", "low")),
                                          Entry(0.5, 1.5, Symbol("forward", "middle"))]})
    motion = synthesize(truth, noise_mm=0.0, drop=0.0, inferred=0.0, fps=100.0)
    forearm = motion.joint("wrist_left") - motion.joint("elbow_left")  # the body's slight sway cancels
    speed = np.linalg.norm(np.diff(forearm, axis=0), axis=1)
    moving = np.flatnonzero(speed > 1e-9)
    assert motion.times[moving[0]] == pytest.approx(0.5, abs=0.011)
    assert motion.times[moving[-1] + 1] == pytest.approx(1.5, abs=0.011)
    peak = moving[np.argmax(speed[moving])]
    assert motion.times[peak] == pytest.approx(1.0, abs=0.02)           # symmetric bell
    s = np.linspace(0, 1, 11)
    assert minimum_jerk(s)[[0, 5, 10]] == pytest.approx([0.0, 0.5, 1.0])


def test_inferred_joints_get_half_confidence_and_extra_noise():
    truth = Score(parts={})
    motion = synthesize(truth, noise_mm=2.0, drop=0.0, inferred=0.05, tail=20.0, seed=1)
    hand = KINECT_JOINTS.index("hand_tip_right")
    inferred = motion.confidence[:, hand] == 0.5
    assert 0.05 < inferred.mean() < 0.5
    track = motion.positions[:, hand] - motion.joint("spine_mid")  # the body's slight sway cancels
    residual = track - np.median(track, axis=0)
    assert np.std(residual[inferred]) > 2 * np.std(residual[~inferred])
    assert np.all(motion.confidence[:, KINECT_JOINTS.index("spine_mid")] == 1.0)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """Run `python -m retarget ...`."""
    return subprocess.run([sys.executable, "-m", "retarget", *args], capture_output=True, text=True, timeout=120)


def test_cli_synth_then_encode(tmp_path):
    truth = random_score(np.random.default_rng(11), beats=5)
    from retarget.io import write_score

    score_path, capture = tmp_path / "truth.json", tmp_path / "capture.csv"
    write_score(truth, score_path)
    done = run_cli("synth", str(score_path), "-o", str(capture), "--noise-mm", "3", "--drop", "0.02", "--seed", "5")
    assert done.returncode == 0, done.stderr
    assert capture.read_text().count("\n") > 100
    printed = run_cli("encode", str(capture))
    assert printed.returncode == 0, printed.stderr
    document = json.loads(printed.stdout)
    assert document["format"] == "retarget.score" and document["meta"]["method"] == "paper"
    out = tmp_path / "score.json"
    assert run_cli("encode", str(capture), "-o", str(out)).returncode == 0
    from retarget.io import read_score

    back = read_score(out)
    assert agreement(truth, back).fraction >= 0.9
    for fmt in ("labaneditor", "gesturebot"):
        done = run_cli("encode", str(capture), "--format", fmt)
        assert done.returncode == 0, done.stderr
        json.loads(done.stdout)


def test_cli_errors_are_one_line(tmp_path):
    score = tmp_path / "s.json"
    from retarget.io import write_score

    write_score(random_score(np.random.default_rng(1), beats=2), score)
    for args, needle in [(("synth", str(score), "-o", str(tmp_path / "c.csv"), "--drop", "1.5"), "--drop"),
                         (("synth", str(tmp_path / "missing.json"), "-o", str(tmp_path / "c.csv")), "no such file"),
                         (("encode", str(tmp_path / "missing.csv")), "no such file"),
                         (("encode", str(score), "--joint-map", str(score)), "BVH")]:
        done = run_cli(*args)
        assert done.returncode == 2
        assert done.stderr.startswith("retarget: error:") and needle in done.stderr
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert not (tmp_path / "c.csv").exists()


def test_a_score_without_hand_columns_keeps_the_hands_in_line_with_the_forearms():
    from retarget.synth import pose

    score = Score(parts={"right_forearm": [Entry(0, 0, Symbol("place", "low")), Entry(0.2, 1.0, Symbol("right", "high"))]})
    times = np.linspace(0.0, 1.5, 46)
    joints = pose(score, times)
    forearm = joints["wrist_right"] - joints["elbow_right"]
    hand = joints["hand_tip_right"] - joints["wrist_right"]
    cos = np.sum(forearm * hand, axis=1) / (np.linalg.norm(forearm, axis=1) * np.linalg.norm(hand, axis=1))
    assert np.allclose(cos, 1.0)
