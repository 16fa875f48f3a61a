"""Processes of a training run: the device, the torchrun process group and the few values
ranks share (stream states, stop flags, counts). Single process when ``WORLD_SIZE`` <= 1."""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Dist:
    """Process group facts: rank, world size, device."""
    rank: int
    world: int
    device: torch.device


def pick_device(name: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> CUDA when available else CPU; ``cuda`` without CUDA is an error."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ValueError("device=cuda but no CUDA device is available")
        return torch.device("cuda", local_rank)
    if name != "cpu":
        raise ValueError(f"device must be auto, cpu or cuda, got {name!r}")
    return torch.device("cpu")


def init_dist(device_name: str) -> Dist:
    """Join the torchrun process group when ``WORLD_SIZE`` > 1, else single process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    device = pick_device(device_name, local)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
        if device.type == "cuda":
            torch.cuda.set_device(device)
    rank = dist.get_rank() if dist.is_initialized() else 0
    return Dist(rank, world, device)


def gather_streams(states: dict[int, tuple[int, int]], d: Dist) -> dict[int, tuple[int, int]]:
    """Every rank's data-stream states ``{stream: (epoch, position)}`` joined."""
    if d.world == 1:
        return dict(states)
    parts: list[Any] = [None] * d.world
    dist.all_gather_object(parts, states)
    return {k: v for p in parts for k, v in p.items()}


def true_on_any_rank(flag: bool, d: Dist) -> bool:
    """True on every rank when it is true on any (so all ranks stop at the same step)."""
    return bool(total_over_ranks(int(flag), d)) if d.world > 1 else flag


def total_over_ranks(x: int, d: Dist) -> int:
    """The sum of ``x`` over all ranks."""
    if d.world == 1:
        return x
    t = torch.tensor([x], dtype=torch.float64, device=d.device)
    dist.all_reduce(t)
    return int(t.item())
