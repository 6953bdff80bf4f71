"""Where the tasks run (sim/executor.py): a Dask cluster gives the same study files as the local
pool, and a worker that dies mid-task costs that task, not the study."""

import json
import os

import pytest
from conftest import REPO, small_hand_set

from sim import cli, executor

distributed = pytest.importorskip("distributed")

#: A tracker that kills its own worker process: once (``KILL_ONCE`` names a file that is
#: removed as it dies), or on every sequence whose first image is noisy (``kill_noisy=True``,
#: the pixel_sigma 60 half of the set: the image's mean absolute difference between
#: neighbouring pixels is ~6 grey levels on the clean render and ~60 with noise).
KILLER = '''
import os
import numpy as np
from trackers.protocol import Estimate

class Killer:
    kind, needs = "hand", "hand"

    def __init__(self, kill_noisy=False):
        self.params = {"kill_noisy": kill_noisy}

    def reset(self, rig, init):
        self.init = init

    def step(self, frame):
        if frame.index == 3:
            img = next(iter(frame.images.values())).astype(float)
            noisy = np.abs(np.diff(img, axis=1)).mean() > 30
            once = os.environ.get("KILL_ONCE", "")
            if (self.params["kill_noisy"] and noisy) or (once and os.path.exists(once) and not os.remove(once)):
                os._exit(9)
        return Estimate(self.init["world_from_hand"], self.init["joints_rad"])
'''


#: A tracker that sleeps in its second step, long enough to be killed while it does.
SLEEPER = '''
import time
from trackers.protocol import Estimate

class Sleeper:
    kind, needs = "hand", "hand"
    params = {}

    def reset(self, rig, init):
        self.init = init

    def step(self, frame):
        if frame.index == 1:
            time.sleep(120)
        return Estimate(self.init["world_from_hand"], self.init["joints_rad"])
'''


@pytest.fixture
def noise_set(tmp_path):
    return small_hand_set(tmp_path, {"noise.pixel_sigma": [0, 60], "seed": [0, 1]}, duration_s=0.2,
                          size_px=(160, 120), focal_px=170)


@pytest.fixture
def killer(tmp_path, monkeypatch):
    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "killer_tracker.py").write_text(KILLER)
    (mod / "sleeper_tracker.py").write_text(SLEEPER)
    # spawned workers (the local pool's and Dask's) find the module through the environment
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(mod), str(REPO), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("KILL_ONCE", str(tmp_path / "kill-once"))  # the file exists only while a kill is wanted
    monkeypatch.syspath_prepend(str(mod))
    return "killer_tracker:Killer"


@pytest.fixture
def cluster():
    import dask

    # one retry is enough to show the rescheduling (Dask's default is 3)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                      silence_logs=40) as c:
            yield c


def _files(study):
    return {n: (study / n).read_bytes() for n in ("study.csv", "aggregate.csv")}


def test_dask_and_local_give_byte_identical_study_files(noise_set, tmp_path, cluster):
    local, dask_out = tmp_path / "local", tmp_path / "dask"
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(local), "-j", "2"]) == 0
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(dask_out), "--executor", "dask",
                     "--scheduler", cluster.scheduler_address]) == 0
    assert _files(local) == _files(dask_out)
    # the sequences themselves are the same too (manifest hashes in set.json)
    shas = [{r["name"]: r["manifest_sha256"] for r in json.loads((d / "sequences/set.json").read_text())["sequences"]}
            for d in (local, dask_out)]
    assert shas[0] == shas[1] and len(shas[0]) == 4


def test_a_killed_dask_worker_costs_the_task_not_the_study(noise_set, tmp_path, killer, cluster, capsys):
    ref = tmp_path / "ref"
    assert cli.main(["study", killer, str(noise_set), "-o", str(ref)]) == 0
    # a worker dies once mid-task: Dask runs the task again elsewhere, the study is complete
    marker = tmp_path / "kill-once"
    marker.write_text("")
    once = tmp_path / "once"
    args = ["--executor", "dask", "--scheduler", cluster.scheduler_address]
    assert cli.main(["study", killer, str(noise_set), "-o", str(once), *args]) == 0
    assert not marker.exists() and _files(once) == _files(ref)
    # a task that always kills its worker fails alone: the clean sequences are studied, exit 2
    capsys.readouterr()
    bad = tmp_path / "bad"
    assert cli.main(["study", killer, str(noise_set), "-o", str(bad), "--param", "kill_noisy=true", *args]) == 2
    err = capsys.readouterr().err
    assert "2 sequences of the study failed" in err and "worker died" in err
    study = json.loads((bad / "study.json").read_text())
    assert sorted(f["name"] for f in study["failed"]) == ["n__pixel_sigma60__seed0", "n__pixel_sigma60__seed1"]
    assert sorted(study["sequences"]) == ["n__pixel_sigma0__seed0", "n__pixel_sigma0__seed1"]


def test_a_killed_local_worker_costs_the_task_not_the_study(noise_set, tmp_path, killer, monkeypatch, capsys):
    monkeypatch.setattr(executor, "MAX_ATTEMPTS", 1)  # isolate a suspect after its first loss
    bad = tmp_path / "bad"
    assert cli.main(["study", killer, str(noise_set), "-o", str(bad), "-j", "2", "--param", "kill_noisy=true"]) == 2
    assert "2 sequences of the study failed" in capsys.readouterr().err
    study = json.loads((bad / "study.json").read_text())
    assert sorted(f["name"] for f in study["failed"]) == ["n__pixel_sigma60__seed0", "n__pixel_sigma60__seed1"]
    rows = (bad / "study.csv").read_text().splitlines()
    assert len(rows) == 3  # the header and the two clean sequences, which shared a pool with the culprits


def test_a_sigterm_stops_the_local_pool_s_workers_too(noise_set, tmp_path, killer):
    """``kill PID`` on a study ends it as Ctrl-C does (sim/cli.py): exit 130, and none of its
    spawned workers (asleep in a tracker's step) outlives it."""
    import signal
    import subprocess
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    seqs = tmp_path / "seqs"
    assert cli.main(["generate-set", str(noise_set), "-o", str(seqs)]) == 0  # the study only tracks
    proc = subprocess.Popen([sys.executable, "-m", "sim.cli", "study", "sleeper_tracker:Sleeper", str(noise_set), "-o",
                             str(tmp_path / "study"), "--sequences", str(seqs), "-j", "2"], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60  # spawning two workers and importing the testbed in them
    workers = []
    try:
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.2)
            # the pool's workers, not multiprocessing's resource tracker
            workers = [c for c in parent.children() if "resource_tracker" not in " ".join(c.cmdline())]
        assert len(workers) == 2, "the study's two workers never started"
        time.sleep(3)  # past their imports: asleep in the Sleeper's step, or on their way there
        proc.send_signal(signal.SIGTERM)
        err = proc.communicate(timeout=60)[1]
        assert proc.returncode == 130 and "interrupted; run the same command again to resume" in err
        alive = psutil.wait_procs(workers, timeout=10)[1]
        assert not alive, f"workers outlived the study: {[w.pid for w in alive]}"
    finally:  # leave no process behind a failure
        for p in [proc, *workers]:
            try:
                p.kill()
            except (ProcessLookupError, psutil.NoSuchProcess):
                pass


def test_bad_executor_choices_are_one_line_errors(noise_set, tmp_path, capsys):
    assert cli.main(["generate-set", str(noise_set), "-o", str(tmp_path / "s"), "--scheduler", "tcp://x:1"]) == 2
    assert "--scheduler needs --executor dask" in capsys.readouterr().err
    assert cli.main(["check-grasps", str(noise_set), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach a Dask scheduler" in err and len(err.strip().splitlines()) == 1


def test_check_grasps_on_dask_gives_the_local_rows(tmp_path, cluster):
    """The physics-only grasp check through the cluster: the same CSV rows as the local pool
    (sorted: rows are appended as trials finish)."""
    from sim.studyset import check_grasps

    doc = {"schema_version": 1, "kind": "set", "name": "pinch",
           "base": str(REPO / "scenarios/grasp/cylinder_cylindrical.yaml"),
           "cases": [{"name": "matchbox_pinch", "set": {"objects.0.type": "matchbox", "objects.0.name": "matchbox",
                                                        "subject.grasp.type": "pinch", "subject.grasp.object": "matchbox"}}],
           "grid": {"subject.participant": [1], "subject.grasp.trial": {"range": 2}}}
    p = tmp_path / "set.yaml"
    p.write_text(json.dumps(doc))  # JSON is YAML
    tables = {}
    for name, kw in (("local", {"jobs": 2}), ("dask", {"executor": "dask", "scheduler": cluster.scheduler_address})):
        tables[name] = check_grasps(p, tmp_path / f"{name}.csv", log=lambda s: None, **kw)
    assert tables["local"] == tables["dask"] and tables["local"]["matchbox_pinch"]["trials"] == 2
    rows = {n: sorted((tmp_path / f"{n}.csv").read_text().splitlines()) for n in ("local", "dask")}
    assert rows["local"] == rows["dask"] and len(rows["local"]) == 3
