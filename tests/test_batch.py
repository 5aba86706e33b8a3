"""`retarget batch`: a small corpus on a LocalCluster; the index, resuming, failures, the dictionary's merge,
a worker killed mid-run, Ctrl-C, and the usage errors. Robots with light models (gesturebot, lfo9) keep it quick."""

from __future__ import annotations

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from retarget import batch, cli
from retarget.dictionary import MotionDictionary, learn
from retarget.io import kinect_csv, read_capture, read_score
from retarget.io.keyposes import read_keyposes
from retarget.io.trajectory import read_trajectory
from retarget.synth import synthesize

GESTURES = ("hello", "away", "beat")
ROBOTS = ("gesturebot", "lfo9")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, shared_data) -> Path:
    """Three library gestures performed by the simulated performer (Kinect CSV, one in a subfolder), the real
    BVH, and a corrupt capture."""
    root = tmp_path_factory.mktemp("corpus")
    (root / "sub").mkdir()
    library = shared_data / "labanotationsuite" / "library"
    for i, name in enumerate(GESTURES):
        score = read_score(library / f"{name}.json")
        kinect_csv.write(synthesize(score, noise_mm=3.0, seed=i), root / ("sub" if i == 2 else ".") / f"{name}.csv")
    shutil.copy(shared_data / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh", root / "walk.bvh")
    (root / "broken.csv").write_text("1234,0.1,0.2\nnot,a,capture\n")
    return root


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of two single-threaded worker processes for the tests that call the API."""
    with batch.connect(workers=2, dashboard=False) as c:
        yield c


def settings(**kw) -> batch.Settings:
    """Batch settings for the light robots."""
    return batch.Settings(robots=ROBOTS, **kw)


def index_rows(out: Path, sql: str) -> list[tuple]:
    """Rows of a query on a run's index."""
    with sqlite3.connect(out / batch.INDEX) as db:
        return db.execute(sql).fetchall()


def test_a_corpus_runs_records_every_take_and_robot_and_a_rerun_skips_it(corpus, client, tmp_path):
    takes = batch.find_takes([corpus])
    assert [t.name for t in takes] == ["away.csv", "broken.csv", "hello.csv", "sub/beat.csv", "walk.bvh"]
    summary = batch.run_batch(takes, tmp_path, settings(), client)
    assert (summary.ran, summary.skipped, summary.exit_status) == (5, 0, 1)
    assert summary.failures == [("broken.csv", "", f"{corpus / 'broken.csv'}, line 1: truncated or malformed row: "
                                                   "3 fields, expected 101 (timestamp + 25 joints x 4)")]
    rows = index_rows(tmp_path, "SELECT take, robot, status, cells_reached, cells_total, error_median_deg, "
                                "keyposes, trajectory FROM results ORDER BY take, robot")
    assert [(r[0], r[1], r[2]) for r in rows] == [(t.name, robot, "failed" if t.name == "broken.csv" else "ok")
                                                 for t in takes for robot in ROBOTS]
    for take, robot, status, reached, total, median, keyposes, trajectory in rows:
        if status != "ok":
            assert reached is None and not list((tmp_path / "takes").glob(f"{take}/*"))
            continue
        kp = read_keyposes(tmp_path / keyposes)
        cells = [info for pose in kp.parts for part, info in pose.items() if part != "torso"]   # a turn, no cell
        assert kp.robot == robot and 0 < reached <= total == len(cells)
        assert reached == sum(i["achieved"] == i["target"] for i in cells)
        assert median == pytest.approx(np.median([i["error_deg"] for i in cells]))
        assert read_trajectory(tmp_path / trajectory).joint_names == kp.joint_names
        assert read_score(tmp_path / "takes" / take / "score.json").times()
    hashes = dict(index_rows(tmp_path, "SELECT take, input_hash FROM takes"))
    assert hashes["hello.csv"] == batch.file_hash(corpus / "hello.csv")

    again = batch.run_batch(takes, tmp_path, settings(), client)
    assert (again.ran, again.skipped) == (1, 4)   # only the broken take is tried again
    assert again.failures == summary.failures
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_changed_input_or_setting_reruns_only_what_it_touches(corpus, client, tmp_path, shared_data):
    work = tmp_path / "corpus"
    shutil.copytree(corpus, work)
    (work / "broken.csv").unlink()
    out = tmp_path / "out"
    takes = batch.find_takes([work])
    batch.run_batch(takes, out, settings(), client)
    before = dict(index_rows(out, "SELECT take || '/' || robot, finished FROM results"))
    hello = read_score(shared_data / "labanotationsuite" / "library" / "hello.json")
    kinect_csv.write(synthesize(hello, noise_mm=3.0, seed=99), work / "hello.csv")   # another performance
    summary = batch.run_batch(takes, out, settings(), client)
    assert (summary.ran, summary.skipped) == (1, 3)
    after = dict(index_rows(out, "SELECT take || '/' || robot, finished FROM results"))
    assert {k for k in after if after[k] != before[k]} == {"hello.csv/gesturebot", "hello.csv/lfo9"}
    summary = batch.run_batch(takes, out, settings(rate_hz=50.0), client)
    assert (summary.ran, summary.skipped) == (4, 0)
    times = read_trajectory(out / "takes" / "away.csv" / "lfo9.trajectory.csv").times
    assert np.diff(times)[0] == pytest.approx(0.02)


def test_the_dictionary_is_the_corpus_learned_in_take_order_once(corpus, client, tmp_path):
    takes = [t for t in batch.find_takes([corpus]) if t.name != "broken.csv"]
    batch.run_batch(takes, tmp_path / "a", settings(), client)
    batch.run_batch(takes, tmp_path / "a", settings(), client)          # a rerun merges nothing twice
    batch.run_batch(takes[::-1], tmp_path / "b", settings(), client)    # another order, another worker first
    with learn([read_capture(t.path) for t in takes], tmp_path / "serial.sqlite") as serial:
        expected = serial.transitions()
        paths = [(p.count, p.directions) for t in expected for p in serial.paths(*_key(t))]
    assert expected and sum(t[4] for t in expected) > len(expected)
    for run in ("a", "b"):
        with MotionDictionary(tmp_path / run / batch.DICTIONARY, readonly=True) as book:
            assert book.transitions() == expected
            got = [(p.count, p.directions) for t in expected for p in book.paths(*_key(t))]
        assert [c for c, _ in got] == [c for c, _ in paths]
        np.testing.assert_allclose(np.array([d for _, d in got]), np.array([d for _, d in paths]), atol=1e-12)


def _key(transition):
    """(part, from Symbol, to Symbol) of a transitions() row."""
    from retarget.dictionary import _symbol
    return transition[0], _symbol(transition[1]), _symbol(transition[2])


def test_a_worker_killed_mid_run_has_its_take_rerun_elsewhere_and_recorded_once(corpus, client, tmp_path):
    work = tmp_path / "corpus"
    work.mkdir()
    for i in range(8):
        os.link(corpus / "hello.csv", work / f"take{i}.csv")
    takes = batch.find_takes([work])
    pids = client.run(os.getpid)
    victim: dict = {}

    def kill_one_busy_worker() -> None:
        """Kill (SIGKILL) a worker the moment it is running a take (its first load of g1 takes a while)."""
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not victim:
            busy = {w: keys for w, keys in client.processing().items() if keys and w in pids}
            if busy:
                worker, keys = next(iter(busy.items()))
                victim.update(worker=worker, keys=list(keys))
                os.kill(pids[worker], signal.SIGKILL)
            time.sleep(0.005)

    killer = threading.Thread(target=kill_one_busy_worker)
    killer.start()
    summary = batch.run_batch(takes, tmp_path / "out", batch.Settings(robots=("g1",)), client)
    killer.join()
    assert victim, "no worker was seen running a take"
    assert summary.failures == [] and summary.ran == 8
    rows = index_rows(tmp_path / "out", "SELECT take, status, worker FROM takes ORDER BY take")
    assert [(t, s) for t, s, _ in rows] == [(t.name, "ok") for t in takes]
    assert victim["worker"] not in {w for _, _, w in rows}
    assert index_rows(tmp_path / "out", "SELECT COUNT(*), COUNT(DISTINCT take) FROM results") == [(8, 8)]


def test_ctrl_c_keeps_what_finished_and_a_rerun_resumes(corpus, tmp_path):
    work = tmp_path / "corpus"
    work.mkdir()
    for i in range(60):
        os.link(corpus / ("hello.csv" if i % 2 else "away.csv"), work / f"take{i:02d}.csv")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "retarget", "batch", str(work), "--robots", "lfo9", "-o", str(out),
               "--workers", "1"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if (out / batch.INDEX).exists() and _count(out) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "retarget: interrupted" in err
    kept = index_rows(out, "SELECT take, status FROM takes")
    assert 2 <= len(kept) < 60 and {s for _, s in kept} == {"ok"}
    for take, _ in kept:
        assert read_trajectory(out / "takes" / take / "lfo9.trajectory.csv").times.size
    assert not list(out.rglob("*.tmp"))
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{60 - len(kept)} takes run, {len(kept)} done before, 0 failed" in rerun.stdout
    assert index_rows(out, "SELECT COUNT(*) FROM takes WHERE status = 'ok'") == [(60,)]


def _count(out: Path) -> int:
    """Takes recorded so far (0 while the index is being made)."""
    try:
        return index_rows(out, "SELECT COUNT(*) FROM takes")[0][0]
    except sqlite3.OperationalError:
        return 0


def test_the_cli_prints_the_dashboard_lists_failures_exits_1_and_reports(corpus, tmp_path, capsys):
    out = tmp_path / "out"
    status = cli.main(["batch", str(corpus / "hello.csv"), str(corpus / "broken.csv"), "--robots", "lfo9",
                       "-o", str(out), "--workers", "1"])
    printed = capsys.readouterr().out
    assert status == 1
    assert printed.startswith("dashboard: http://")
    assert f"failed: broken.csv: {corpus / 'broken.csv'}, line 1:" in printed
    assert "2 takes run, 0 done before, 1 failed" in printed
    assert cli.main(["batch", "--report", str(out)]) == 0
    report = capsys.readouterr().out.splitlines()
    assert report[0].startswith(f"{out}: 2 takes, 1 read and encoded, 1 failed")
    assert report[2].split()[:2] == ["lfo9", "1/2"]
    assert report[-1].startswith("failed: broken.csv: ")


@pytest.mark.parametrize("argv, message", [
    (["batch", "{corpus}", "-o", "{out}"], "field '--robots': give at least one robot"),
    (["batch", "{corpus}", "--robots", "nosuchbot", "-o", "{out}"], "unknown robot 'nosuchbot'"),
    (["batch", "{corpus}/missing.csv", "--robots", "lfo9", "-o", "{out}"], "missing.csv: no such file or folder"),
    (["batch", "{corpus}", "--robots", "lfo9"], "field '-o': give the output folder"),
    (["batch", "--robots", "lfo9", "-o", "{out}"], "field 'INPUTS': give the takes"),
    (["batch", "{corpus}", "--robots", "lfo9", "-o", "{out}", "--marker-map", "{corpus}/broken.csv"],
     "broken.csv, line 1: not valid JSON"),
    (["batch", "--report", "{out}"], "index.sqlite: no batch index here"),
    (["batch", "{corpus}", "--robots", "lfo9", "-o", "{out}", "--scheduler", "tcp://x:1", "--workers", "2"],
     "field '--workers'"),
])
def test_usage_errors_are_one_line_exit_2_and_write_nothing(corpus, tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    status = cli.main([a.format(corpus=corpus, out=out) for a in argv])
    err = capsys.readouterr().err.strip()
    assert status == 2 and err.startswith("retarget: error: ") and message in err and "\n" not in err
    assert not out.exists()
