"""Round trip on the simulated performer: random scores -> Kinect captures -> encode -> the same score?

For each of N random scores (default 200) the performer records a capture with Gaussian noise (default
10 mm per coordinate), dropped frames and inferred-joint episodes; the paper method encodes it. Reported:
the share of states given back in order (per part and overall; extra states count against it), and the
error of the key-frame times (when each state is reached) in frames. 1 cm of 3-D RMS noise is
--noise-mm 5.8 (per coordinate).

With --bound, also the best share within 2 frames that any unbiased estimate of the arrival times could
reach from each segment's own track (its Cramer-Rao bound): per true movement, a minimum-jerk progress
curve with free start, end and levels, seen at the capture's own frames (dropped ones missing, inferred
ones with their extra noise) through the direction noise sqrt(2) x noise / segment length; the share is
that of a Gaussian error with the bound's spread. The torso (a smoothed shoulder line) is left out.

    python problems/roundtrip.py [--scores 200] [--noise-mm 10] [--drop 0.03] [--seed 0] [--bound]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from retarget.motion import Motion
from retarget.notation import PARTS, SEGMENTS, Score, angle_deg
from retarget.observe import encode
from retarget.synth import agreement, minimum_jerk, random_score, synthesize

MIN_MOVE_TIME = 0.4   # synth's default: a movement given less time starts earlier
INFERRED_NOISE = 3.0  # synth's default: an inferred joint's extra noise is 3 x noise_mm


def main(argv: list[str] | None = None) -> int:
    """Run the round trip and print per-part agreement and timing."""
    ap = argparse.ArgumentParser(prog="roundtrip", description=__doc__.splitlines()[0])
    ap.add_argument("--scores", type=int, default=200)
    ap.add_argument("--noise-mm", type=float, default=10.0)
    ap.add_argument("--drop", type=float, default=0.03)
    ap.add_argument("--inferred", type=float, default=0.01, help="chance per frame of an inferred episode")
    ap.add_argument("--seed", type=int, default=0, help="first seed; score k uses seed + k")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--bound", action="store_true", help="also the Cramer-Rao bound of the share within 2 frames")
    args = ap.parse_args(argv)
    frame = 1.0 / args.fps
    counts = {p: np.zeros(3, dtype=int) for p in PARTS}   # matched, true, observed
    errors: dict[str, list[np.ndarray]] = {p: [] for p in PARTS}
    bounds: dict[str, list[float]] = {p: [] for p in SEGMENTS}
    started = time.perf_counter()
    for k in range(args.scores):
        seed = args.seed + k
        truth = random_score(np.random.default_rng(seed))
        motion = synthesize(truth, fps=args.fps, noise_mm=args.noise_mm, drop=args.drop,
                            inferred=args.inferred, seed=seed)
        observed = encode(motion)
        if args.bound:
            for part in SEGMENTS:
                bounds[part] += arrival_bounds(truth, motion, part, args.noise_mm)
        for part in PARTS:
            ag = agreement(truth, observed, (part,))
            counts[part] += (ag.matched, ag.states, ag.observed)
            errors[part].append(ag.time_errors[1:] / frame)  # the first state is at 0 by construction
    elapsed = time.perf_counter() - started
    print(f"round trip: {args.scores} random scores, noise {args.noise_mm:g} mm per coordinate, "
          f"drop {args.drop:g}, inferred episodes {args.inferred:g}/frame, {args.fps:g} fps ({elapsed:.1f} s)")
    print(f"{'':<50}key-frame error (frames)")
    print(f"{'part':<16} {'states':>7} {'matched':>8} {'extra':>6} {'agree':>8}   "
          f"{'median':>6} {'p90':>6} {'p99':>6} {'<=2':>7}" + (f" {'bound':>7}" if args.bound else ""))
    total = np.zeros(3, dtype=int)
    every, best = [], []
    for part in PARTS:
        e = np.concatenate(errors[part]) if errors[part] else np.zeros(0)
        every.append(e)
        total += counts[part]
        best += bounds.get(part, [])
        print(_row(part, counts[part], e) + (_share(bounds.get(part, [])) if args.bound else ""))
    print(_row("all", total, np.concatenate(every)))
    if args.bound:
        print(f"{'all but torso':<16} {'':>7} {'':>8} {'':>6} {'':>8}   "
              f"{_stats(np.concatenate([np.concatenate(errors[p]) for p in SEGMENTS]))}{_share(best)}")
    return 0


def _row(name: str, count: np.ndarray, e: np.ndarray) -> str:
    """One table row: states, matched, extra, agreement, key-frame error statistics."""
    matched, true, seen = (int(c) for c in count)
    return (f"{name:<16} {true:>7} {matched:>8} {seen - matched:>6} {matched / max(true, seen, 1):>8.2%}   "
            f"{_stats(e)}")


def _stats(e: np.ndarray) -> str:
    """Median, p90, p99 and share within 2 frames of key-frame errors."""
    if len(e) == 0:
        return "-"
    return (f"{np.median(e):>6.2f} {np.percentile(e, 90):>6.2f} {np.percentile(e, 99):>6.2f} "
            f"{np.mean(e <= 2.0):>7.1%}")


def _share(bound_frames: list[float]) -> str:
    """Expected share within 2 frames of Gaussian errors with the given spreads (frames)."""
    if not bound_frames:
        return f" {'-':>7}"
    return f" {np.mean([math.erf(2.0 / (sd * math.sqrt(2.0))) for sd in bound_frames]):>7.1%}"


def arrival_bounds(truth: Score, motion: Motion, part: str, noise_mm: float) -> list[float]:
    """Cramer-Rao bound (frames) on the arrival time of each true movement of one segment's column.

    Progress q(t) = a + (b - a) minimum_jerk((t - s) / (e - s)) with a = 0, b = 1 at the truth; the samples
    are the capture's frames from the previous arrival to the next departure, each with the variance of
    the segment direction's in-plane angle over the movement's amplitude.
    """
    entries = truth.parts.get(part, [])
    if len(entries) < 2 or noise_mm <= 0:
        return []
    parent, child = SEGMENTS[part]
    joints = motion.joints
    length = float(np.median(np.linalg.norm(motion.positions[:, joints.index(child)]
                                            - motion.positions[:, joints.index(parent)], axis=1)))
    # per-frame variance of each joint (an inferred one has the extra jitter), in m^2
    var = np.zeros(motion.n_frames)
    for joint in (parent, child):
        inferred = motion.confidence[:, joints.index(joint)] < 1.0
        var += (noise_mm * 1e-3) ** 2 * np.where(inferred, 1.0 + INFERRED_NOISE ** 2, 1.0)
    angle_var = var / length ** 2
    frame = float(np.median(np.diff(motion.times)))
    ends = [e.end for e in entries]
    starts = [max(ends[i - 1], min(entries[i].start, ends[i] - MIN_MOVE_TIME)) for i in range(1, len(entries))]
    out = []
    for i in range(1, len(entries)):
        s, e = starts[i - 1], ends[i]
        hi = starts[i] if i < len(starts) else motion.times[-1]
        sel = (motion.times >= ends[i - 1] - 1e-9) & (motion.times <= hi + 1e-9)
        t, v = motion.times[sel], angle_var[sel]
        amplitude = math.radians(angle_deg(entries[i - 1].symbol.vector(), entries[i].symbol.vector()))
        span = e - s
        u = np.clip((t - s) / span, 0.0, 1.0)
        m = minimum_jerk(u)
        dm = 30.0 * u ** 2 * (1.0 - u) ** 2
        jac = np.stack([1.0 - m, m, dm * (u - 1.0) / span, -dm * u / span], axis=1)
        fisher = (jac / (v / amplitude ** 2)[:, None]).T @ jac
        out.append(math.sqrt(np.linalg.inv(fisher)[3, 3]) / frame)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
