"""Data-parallel training under torchrun with 2 CPU processes (gloo), same config as 1 process."""
from __future__ import annotations

import os
import subprocess
import sys

import torch

from tests.helpers.shards import make_shards


def test_torchrun_two_cpu_processes(tmp_path):
    make_shards(tmp_path / "shards", n_per_scan=3, samples_per_shard=2)
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
    r = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
         "-m", "train", f"data={tmp_path / 'shards'}", f"out={out}", "steps=3", "width=48",
         "height=64", "batch_size=2", "workers=0", "device=cpu", "model.widths=[8,16,32]",
         "toc_box_m=[0.27,0.11,0.15]", "val_every=0", "ckpt_every=0"],
        capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    ck = torch.load(out / "last.ckpt", weights_only=True)
    assert ck["step"] == 3 and ck["data"]["world"] == 2
    # each rank consumed its own stream: 3 batches of 2 samples from each
    assert sorted(ck["data"]["streams"]) == ["0", "1"]
    assert all(pos >= 6 or epoch > 0 for epoch, pos in ck["data"]["streams"].values())
    assert (out / "metrics.json").is_file()
