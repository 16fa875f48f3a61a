"""Benchmark of the predictor: loader images/s vs training-step images/s, inference s/image.

    python -m benchmarks.train_speed [data=DIR] [workers=2] [batches=6] [threads=2]

Uses the shards in ``data`` (default ``data/shards`` when it holds complete shards), else
writes temporary shards of random 480x640 label maps (decoding cost does not depend on the
content). The network and image sizes are train.config.TrainConfig's defaults, in the channels-last layout training and predict use. Prints
one table; wall seconds on a loaded machine are noisy, so CPU seconds are printed beside them.
"""
from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.exr import encode_maps
from foot.io.shards import shard_urls, write_shard
from train.config import TrainConfig
from train.data import StreamSpec, TrainStream
from train.losses import total_loss
from train.network import FootNet, count_parameters


def random_shards(folder: Path, n: int, hw: tuple[int, int], seed: int) -> list[str]:
    """``n`` samples of random maps in shards of 8 (two scans), for loader timing."""
    rng = np.random.default_rng(seed)
    samples = []
    for i in range(n):
        mask = (rng.random(hw) > 0.5).astype(np.float32)
        nrm = rng.normal(size=hw + (3,)).astype(np.float32)
        maps = {"rgb": rng.random(hw + (3,)).astype(np.float32), "mask": mask,
                "toc": rng.random(hw + (3,)).astype(np.float32) * mask[..., None],
                "normal": nrm / np.linalg.norm(nrm, axis=-1, keepdims=True),
                "depth": rng.random(hw).astype(np.float32)}
        samples.append({"__key__": f"s{i:05d}", "exr": encode_maps(maps),
                        "json": {"id": f"s{i:05d}", "scan_id": f"scan_{i % 2:02d}"}})
    for k in range(0, n, 8):
        write_shard(folder, k // 8, samples[k:k + 8])
    return shard_urls(folder)


def loader_rate(urls: list[str], cfg: TrainConfig, workers: int, batches: int) -> float:
    """Augmented training images per second out of the DataLoader (after one warm-up batch)."""
    spec = StreamSpec(tuple(urls), (cfg.height, cfg.width), cfg.aug, cfg.batch_size, cfg.seed)
    loader = torch.utils.data.DataLoader(TrainStream(spec, 0, 1, workers), batch_size=None,
                                         num_workers=workers)
    it = iter(loader)
    next(it)
    t = time.perf_counter()
    for _ in range(batches):
        next(it)
    return batches * cfg.batch_size / (time.perf_counter() - t)


def step_rate(cfg: TrainConfig, steps: int) -> tuple[float, float]:
    """Training images/s (forward, backward, AdamW) and CPU seconds per step."""
    net = FootNet(cfg.model).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3)
    b, h, w = cfg.batch_size, cfg.height, cfg.width
    image = torch.rand(b, 3, h, w).contiguous(memory_format=torch.channels_last)
    batch = {"image": image, "mask": (torch.rand(b, 1, h, w) > 0.5).float(),
             "toc": torch.rand(b, 3, h, w), "valid": torch.rand(b, 1, h, w) > 0.5,
             "normal": torch.nn.functional.normalize(torch.randn(b, 3, h, w), dim=1)}
    times, cpu = [], []
    for _ in range(steps + 1):
        t, c = time.perf_counter(), time.process_time()
        loss, _ = total_loss(net(batch["image"]), batch, cfg.loss)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return b / float(np.median(times[1:])), float(np.median(cpu[1:]))


@torch.no_grad()
def inference_time(cfg: TrainConfig, hw: tuple[int, int], repeats: int) -> tuple[float, float]:
    """Median wall and CPU seconds of one forward pass on one image of size hw."""
    net = FootNet(cfg.model).eval().to(memory_format=torch.channels_last)
    x = torch.rand(1, 3, *hw).contiguous(memory_format=torch.channels_last)
    net(x)
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        net(x)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return float(np.median(times)), float(np.median(cpu))


@dataclass(frozen=True)
class SpeedArgs:
    """The benchmark's arguments."""

    data: str = "data/shards"
    """Shard folder the loader reads (random 480x640 shards when it has none)."""
    workers: int = 2
    """Loader worker processes."""
    batches: int = 6
    """Timed loader batches, and timed training steps."""
    threads: int = 2
    """Torch threads of this process."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(SpeedArgs, sys.argv[1:] if argv is None else argv, __doc__)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = TrainConfig()
    with tempfile.TemporaryDirectory() as tmp:
        urls = shard_urls(args.data) if Path(args.data).is_dir() else []
        source = args.data
        if not urls:
            urls = random_shards(Path(tmp), 8 * max(2, args.workers) * 2, (640, 480), 0)
            source = "random 480x640 maps"
        load = loader_rate(urls, cfg, args.workers, args.batches)
    train_ips, step_cpu = step_rate(cfg, args.batches)
    wall, cpu = inference_time(cfg, (640, 480), 5)
    rows = [
        ("network parameters", f"{count_parameters(FootNet(cfg.model)):,}", str(cfg.model.widths)),
        ("loader images/s", f"{load:.1f}", f"{args.workers} workers, {source}, -> {cfg.width}x{cfg.height}"),
        ("training images/s", f"{train_ips:.1f}", f"batch {cfg.batch_size} at {cfg.width}x{cfg.height}, "
                                                   f"{step_cpu:.2f} CPU-s/step, {args.threads} threads"),
        ("inference s/image 480x640", f"{wall:.3f}", f"{cpu:.3f} CPU-s, {args.threads} threads"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"{'measure':<{width}}  {'value':>10}  notes")
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:>10}  {note}")
    print(f"loader / training ratio: {load / train_ips:.1f} (must stay > 1)")


if __name__ == "__main__":
    main()
