"""The SLURM launcher for real: a one-node cluster (Debian's slurm-wlm), a 4-shard render
sweep (one job at a time), a queued job cancelled mid-sweep with ``scancel``, and the rerun
ending with every sample exactly once. (A job killed while rendering resumes within its
shard: tests/test_synth_cli.py::test_killed_run_resumes_to_the_same_dataset.)"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import slurm_cluster
from foot.io.shards import complete_shards, iter_shard

pytestmark = [pytest.mark.slow, pytest.mark.blender]
REPO = Path(__file__).resolve().parents[1]
N_PER_SHARD = 8


@pytest.fixture()
def cluster(tmp_path):
    if not slurm_cluster.available():
        pytest.skip("slurm-wlm and munge are not installed (apt-get install slurm-wlm munge)")
    c = slurm_cluster.Cluster(tmp_path / "slurm")
    yield c
    subprocess.run(["scancel", "--user=root"], env=c.env, capture_output=True)
    c.stop()


def _sweep(tmp_path, scans):
    return [sys.executable, "-m", "synth.dataset", "-m", "hydra/launcher=render_slurm", f"out={tmp_path / 'out'}",
            f"n={4 * N_PER_SHARD}", f"shard_size={N_PER_SHARD}", "shards=range(0,4)", f"scans={scans}", "width=64", "height=48", "spp=1",
            "threads=1", "workers=0", "hydra.launcher.gpus_per_node=0", f"hydra.launcher.cpus_per_task={os.cpu_count() or 1}",
            "hydra.launcher.mem_gb=1", "hydra.launcher.timeout_min=10", f"hydra.sweep.dir={tmp_path / 'multirun'}"]


def test_slurm_sweep_survives_a_cancelled_job(tmp_path, cluster):
    from tests.helpers.toy import write_toy_scan
    write_toy_scan(tmp_path / "scans" / "toy_a")
    env = {**cluster.env, "OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
    proc = subprocess.Popen(_sweep(tmp_path, tmp_path / "scans"), cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline, cancelled = time.time() + 240, None
    while time.time() < deadline and cancelled is None and proc.poll() is None:
        pending = subprocess.run(["squeue", "-h", "-t", "PD", "-r", "-o", "%i"], env=cluster.env,
                                 capture_output=True, text=True).stdout.split()
        if pending and list((tmp_path / "out" / ".partial").glob("*/*.exr")):  # the sweep is under way
            job = pending[-1]                      # array task K renders shard K
            subprocess.run(["scancel", job], env=cluster.env, check=True)
            cancelled = int(job.split("_")[-1])
        time.sleep(0.1)
    assert cancelled is not None, "no job was queued long enough to be cancelled"
    deadline = time.time() + 240
    while time.time() < deadline and cluster.jobs():
        time.sleep(0.5)
    # without SLURM accounting (sacct) submitit cannot see that a job was cancelled and waits
    # for its result: the user stops the launcher, as here, and reruns
    proc.terminate()
    proc.wait(timeout=60)
    assert cancelled not in complete_shards(tmp_path / "out"), "the cancelled job still completed its shard"
    again = subprocess.run(_sweep(tmp_path, tmp_path / "scans"), cwd=REPO, env=env, capture_output=True,
                           text=True, timeout=400)
    assert again.returncode == 0, again.stderr[-2000:]
    done = complete_shards(tmp_path / "out")
    assert sorted(done) == [0, 1, 2, 3]
    keys = [k for i in done for k, _, _ in iter_shard(tmp_path / "out" / f"shard-{i:06d}.tar")]
    assert sorted(keys) == [f"{i:08d}" for i in range(4 * N_PER_SHARD)]   # every sample exactly once
    assert not (tmp_path / "out" / ".partial").exists()
