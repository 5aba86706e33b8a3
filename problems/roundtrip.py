"""Round trip on the simulated performer: random scores -> Kinect captures -> encode -> the same score?

For each of N random scores (default 200) the performer records a capture with Gaussian noise (default
10 mm per coordinate), dropped frames and inferred-joint episodes; the paper method encodes it. Reported:
the share of states given back in order (per part and overall; extra states count against it), and the
error of the key-frame times (when each state is reached) in frames.

    /work/venv/bin/python problems/roundtrip.py [--scores 200] [--noise-mm 10] [--drop 0.03] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from retarget.notation import PARTS
from retarget.observe import encode
from retarget.synth import agreement, random_score, synthesize


def main(argv: list[str] | None = None) -> int:
    """Run the round trip and print per-part agreement and timing."""
    ap = argparse.ArgumentParser(prog="roundtrip", description=__doc__.splitlines()[0])
    ap.add_argument("--scores", type=int, default=200)
    ap.add_argument("--noise-mm", type=float, default=10.0)
    ap.add_argument("--drop", type=float, default=0.03)
    ap.add_argument("--inferred", type=float, default=0.01, help="chance per frame of an inferred episode")
    ap.add_argument("--seed", type=int, default=0, help="first seed; score k uses seed + k")
    ap.add_argument("--fps", type=float, default=30.0)
    args = ap.parse_args(argv)
    frame = 1.0 / args.fps
    counts = {p: np.zeros(3, dtype=int) for p in PARTS}   # matched, true, observed
    errors: dict[str, list[np.ndarray]] = {p: [] for p in PARTS}
    started = time.perf_counter()
    for k in range(args.scores):
        seed = args.seed + k
        truth = random_score(np.random.default_rng(seed))
        motion = synthesize(truth, fps=args.fps, noise_mm=args.noise_mm, drop=args.drop,
                            inferred=args.inferred, seed=seed)
        observed = encode(motion)
        for part in PARTS:
            ag = agreement(truth, observed, (part,))
            counts[part] += (ag.matched, ag.states, ag.observed)
            errors[part].append(ag.time_errors[1:] / frame)  # the first state is at 0 by construction
    elapsed = time.perf_counter() - started
    print(f"round trip: {args.scores} random scores, noise {args.noise_mm:g} mm per coordinate, "
          f"drop {args.drop:g}, inferred episodes {args.inferred:g}/frame, {args.fps:g} fps ({elapsed:.1f} s)")
    print(f"{'':<50}key-frame error (frames)")
    print(f"{'part':<16} {'states':>7} {'matched':>8} {'extra':>6} {'agree':>8}   "
          f"{'median':>6} {'p90':>6} {'p99':>6} {'<=2':>7}")
    total = np.zeros(3, dtype=int)
    every = []
    for part in PARTS:
        e = np.concatenate(errors[part]) if errors[part] else np.zeros(0)
        every.append(e)
        total += counts[part]
        print(_row(part, counts[part], e))
    print(_row("all", total, np.concatenate(every)))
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


if __name__ == "__main__":
    raise SystemExit(main())
