"""Batch benchmark: a corpus of several hundred takes through `retarget.batch`, serial and on Dask.

The corpus is made from what shared/data has: the 92 library gestures performed by the simulated performer at
`--noise` levels x `--seeds` (written as Kinect CSV), plus the real Kinect captures and the BVH. Measured:
throughput (takes/s, robots loaded before the clock everywhere) serial (process_take in this process, no
Dask), on a LocalCluster of 1 worker and of 2 workers (goal: 2 workers >= 1.8 x one); Dask's overhead per task (a worker's wall time per take less the
serial time per take); memory per worker (resident set after the run); and the scaling to more workers,
estimated from the time per task and what the client spends per finished take (recording it in the index),
which a single client does one take at a time: past compute / client time workers wait for the client.

    python problems/batch_bench.py [--robots gesturebot,g1] [--noise 2,6] [--seeds 0,1]
    retarget bench batch_bench [same options]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

import psutil
from distributed import wait

from retarget import batch
from retarget.io import kinect_csv, read_score
from retarget.synth import synthesize

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def make_corpus(folder: Path, noise: list[float], seeds: list[int]) -> int:
    """Write the corpus into folder; the number of takes."""
    library = sorted((DATA / "labanotationsuite" / "library").glob("*.json"))
    for path in library:
        score = read_score(path)
        for level in noise:
            for seed in seeds:
                kinect_csv.write(synthesize(score, noise_mm=level, seed=seed),
                                 folder / "synth" / f"{path.stem}_n{level:g}_s{seed}.csv")
    real = sorted((DATA / "labanotationsuite" / "kinect").glob("*.csv")) + sorted((DATA / "bvh").glob("*.bvh"))
    for path in real:
        os.symlink(path, folder / path.name)
    return len(library) * len(noise) * len(seeds) + len(real)


def serial(takes: list[batch.Take], out: Path, settings: batch.Settings) -> tuple[float, float, float]:
    """(seconds for all takes, of which loading the robots, seconds per take recorded in the index): no Dask."""
    robots = [(r, settings.robot_hash(r)) for r in settings.robots]
    start = time.perf_counter()
    for robot, robot_hash in robots:
        batch._decoder(robot, robot_hash)
    loading = time.perf_counter() - start
    results = [batch.process_take(t, robots, settings, str(out)) for t in takes]
    elapsed = time.perf_counter() - start
    hashes, take_hash = dict(robots), settings.take_hash()
    with batch.Index(out / batch.INDEX) as index:
        start = time.perf_counter()
        for result in results:
            index.record(result, batch.file_hash(result.take.path), take_hash, hashes)
        record = (time.perf_counter() - start) / len(results)
    return elapsed, loading, record


def on_dask(takes: list[batch.Take], out: Path, settings: batch.Settings, workers: int) -> tuple[float, list[int]]:
    """(seconds for the run on a LocalCluster of `workers`, started and warmed before the clock as the serial run's
    robot loading is left out of its per-take time; worker RSS bytes)."""
    robots = [(r, settings.robot_hash(r)) for r in settings.robots]
    with batch.connect(workers=workers, dashboard=False) as client:
        # each worker loads the decoders in its task thread (they stay there: nothing comes back)
        wait([client.submit(batch._decoder, robot, robot_hash, workers=[w], pure=False)
              for w in client.scheduler_info()["workers"] for robot, robot_hash in robots])
        start = time.perf_counter()
        summary = batch.run_batch(takes, out, settings, client)
        elapsed = time.perf_counter() - start
        rss = sorted(client.run(lambda: psutil.Process().memory_info().rss).values())
    assert summary.ran == len(takes), summary
    return elapsed, rss


def main(argv: list[str] | None = None) -> int:
    """Build the corpus, run it three ways, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="gesturebot,g1")
    parser.add_argument("--noise", default="2,6", help="noise levels in mm, comma-separated")
    parser.add_argument("--seeds", default="0,1", help="performer seeds, comma-separated")
    args = parser.parse_args(argv)
    logging.getLogger("retarget").setLevel(logging.ERROR)   # the robots' skipped columns, once per take
    settings = batch.Settings(robots=tuple(args.robots.split(",")))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "corpus" / "synth").mkdir(parents=True)
        start = time.perf_counter()
        n = make_corpus(root / "corpus", [float(x) for x in args.noise.split(",")], [int(s) for s in args.seeds.split(",")])
        takes = batch.find_takes([root / "corpus"])
        print(f"corpus: {n} takes ({time.perf_counter() - start:.1f} s to make), robots {', '.join(settings.robots)}")
        t_serial, loading, record = serial(takes, root / "serial", settings)
        per_take = (t_serial - loading) / n
        t1, rss1 = on_dask(takes, root / "one", settings, 1)
        t2, rss2 = on_dask(takes, root / "two", settings, 2)
    print(f"{'run':<12} {'seconds':>8} {'takes/s':>8}")
    for name, seconds in (("serial", t_serial - loading), ("1 worker", t1), ("2 workers", t2)):
        print(f"{name:<12} {seconds:>8.2f} {n / seconds:>8.1f}")
    print(f"2 workers / 1 worker: {t1 / t2:.2f}x (goal >= 1.8x)")
    print(f"serial: {per_take * 1e3:.1f} ms per take, {loading:.2f} s loading the robots once")
    print(f"Dask overhead per task (1 worker): {(t1 / n - per_take) * 1e3:.1f} ms")
    print(f"memory per worker after the run: {', '.join(f'{b / 2**20:.0f} MiB' for b in rss2)} (1 worker: "
          f"{rss1[0] / 2**20:.0f} MiB)")
    client_per_take = record
    print(f"client per finished take (index transaction, serial measure): {client_per_take * 1e3:.2f} ms")
    limit = per_take / client_per_take
    print(f"scaling estimate: workers x {per_take * 1e3:.1f} ms per take until the client's "
          f"{client_per_take * 1e3:.2f} ms per take is the bottleneck: ~{limit:.0f} workers "
          f"(~{1 / client_per_take:.0f} takes/s at most from one client and one index)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
