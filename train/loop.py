"""The training run: single process or ``torchrun`` DDP (gloo on CPU, nccl on CUDA).

:func:`train` takes a :class:`~train.config.TrainConfig` and writes into ``cfg.out``:
``last.ckpt`` (atomic, with the resolved config; resumed from when present),
``tb/`` (TensorBoard), ``grids/step_NNNNNN.png``, ``metrics.json`` (last validation) and
``metrics.jsonl`` (all validations). Only rank 0 writes; every rank trains on its own streams.
"""
from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any, Optional

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from foot.io.atomic import write_json_atomic
from foot.model.numpy_model import default_model
from train.checkpoint import load_checkpoint, load_weights, model_config_of, retarget_toc, save_checkpoint
from foot.config import from_dict, to_dict
from train.config import TrainConfig
from train.data import StreamSpec, TrainStream
from train.plan import bad_shards, plan_run
from train.dist import Dist, gather_streams, init_dist, total_over_ranks, true_on_any_rank
from train.losses import total_loss
from train.network import FootNet, count_parameters
from train.validate import autocast, to_device, validate
from train.viz import save_png

log = logging.getLogger(__name__)


def lr_factor(step: int, total: int, warmup: int, final: float) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine from 1 to ``final`` at ``total``."""
    if step < warmup:
        return (step + 1) / warmup
    t = min(1.0, (step - warmup) / max(1, total - warmup))
    return final + (1 - final) * 0.5 * (1 + math.cos(math.pi * t))


def template_box(cfg: TrainConfig) -> tuple[float, float, float]:
    """Template TOC box size (metres): config, else foot.model's toc_hi - toc_lo, else fallback."""
    if cfg.toc_box_m is not None:
        return tuple(float(v) for v in cfg.toc_box_m)
    try:
        m = default_model()
        return tuple(float(v) for v in (m.toc_hi - m.toc_lo))
    except Exception as e:  # the model may be missing or fail to build: metrics still work
        log.warning("toc box from foot.model unavailable (%s); using %s m", e, cfg.toc_box_fallback_m)
        return tuple(cfg.toc_box_fallback_m)


def finite_json(x):
    """``x`` with NaN / inf floats as None (strict JSON readers refuse NaN)."""
    if isinstance(x, dict):
        return {k: finite_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_json(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


#: settings a resumed run must share with its checkpoint (data order, sizes, schedule, losses)
RESUME_KEYS = ("data", "more_data", "steps", "epochs", "width", "height", "batch_size", "seed", "shuffle_buffer",
               "val_scans", "aug", "loss", "optim", "init")


def changed_settings(saved: dict, now: dict) -> list[str]:
    """``key: saved -> now`` for each of :data:`RESUME_KEYS` that differs."""
    norm = lambda v: json.loads(json.dumps(v, default=str))  # noqa: E731  (tuples == lists)
    return [f"{k}: {saved.get(k)!r} -> {now.get(k)!r}" for k in RESUME_KEYS
            if k in saved and norm(saved.get(k)) != norm(now.get(k))]


class Run:
    """Mutable state of one run (model, optimiser, data positions) and its writers."""

    def __init__(self, cfg: TrainConfig, d: Dist):
        self.cfg, self.d = cfg, d
        self.out = Path(cfg.out)
        self.urls, self.val_urls, self.val_scans, self.steps = plan_run(cfg, d.world)
        self.bad_shards = bad_shards(cfg, self.urls)
        torch.manual_seed(cfg.seed)
        self.model = FootNet(cfg.model).to(d.device)
        self.layout = torch.channels_last if cfg.channels_last else torch.contiguous_format
        self.model = self.model.to(memory_format=self.layout)
        o = cfg.optim
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=o.lr, weight_decay=o.weight_decay)
        self.sched = torch.optim.lr_scheduler.LambdaLR(
            self.opt, lambda s: lr_factor(s, self.steps, o.warmup_steps, o.final_lr_frac))
        self.amp = cfg.amp and d.device.type == "cuda"
        fp16 = self.amp and not torch.cuda.is_bf16_supported()
        self.scaler = torch.amp.GradScaler("cuda", enabled=fp16)
        self.step, self.skipped, self.streams, self.metrics = 0, 0, {}, {}
        self.train_s = 0.0  # wall seconds spent in the training loop, over every invocation
        self.workers = max(cfg.workers, 0)
        self.box = template_box(cfg)
        self.tb = None

    def spec(self, train: bool) -> StreamSpec:
        c = self.cfg
        return StreamSpec(tuple(self.urls if train else self.val_urls), (c.height, c.width), c.aug, c.batch_size, c.seed,
                          c.loss.fg_threshold, c.shuffle_buffer, self.val_scans,
                          exclude=train, augment=train)

    def resume(self, path: Path) -> None:
        """Restore everything from ``path``; a different network config is an error."""
        ck = load_checkpoint(path, map_location=self.d.device)
        if ck["model_config"] != to_dict(self.cfg.model):
            raise ValueError(f"checkpoint {path} was trained with model {ck['model_config']}, "
                             f"the config asks for {to_dict(self.cfg.model)}: use another out=")
        changed = changed_settings(ck.get("config") or {}, to_dict(self.cfg))
        if changed:
            raise ValueError(f"checkpoint {path} was trained with other settings ({'; '.join(changed)}): "
                             "resuming would not continue that run; use another out= (or the old settings; "
                             "budget_s= splits one run over several invocations)")
        self.model.load_state_dict(ck["model"])
        self.opt.load_state_dict(ck["optimizer"])
        self.sched.load_state_dict(ck["scheduler"])
        self.scaler.load_state_dict(ck["scaler"])
        self.step, self.metrics = ck["step"], ck.get("metrics", {})
        self.train_s = float(ck.get("train_s", 0.0))
        self.skipped = ck["skipped"] if self.d.rank == 0 else 0  # the saved count is the total
        data = ck["data"]
        if data["workers"] == max(self.workers, 1) and data["world"] == self.d.world:
            self.streams = {int(k): tuple(v) for k, v in data["streams"].items()}
        else:  # other stream layout: start fresh epochs (no longer bit-exact)
            log.warning("resuming with %d workers x %d processes instead of %d x %d: new data order",
                        self.workers, self.d.world, data["workers"], data["world"])
            nxt = 1 + max((e for e, _ in data["streams"].values()), default=0)
            self.streams = {s: (nxt, 0) for s in range(self.d.world * max(self.workers, 1))}

    def start_from(self, path: Path) -> None:
        """Load the weights of checkpoint ``path`` (fine-tuning); a different network config
        is an error, except footedness and paper parts that ``path`` lacks (they start fresh)
        and the TOC range (:func:`train.checkpoint.retarget_toc`)."""
        ck = load_checkpoint(path, map_location=self.d.device)
        theirs, ours = model_config_of(ck), to_dict(self.cfg.model)
        ours["toc_range"] = tuple(ours["toc_range"])
        grown = {k: theirs[k] or ours[k] for k in ("side_head", "side_global", "paper_head")}
        grow = grown != {k: theirs[k] for k in grown}
        if {**theirs, **grown, "toc_range": ours["toc_range"]} != ours:
            raise ValueError(f"init={path} was trained with model {theirs}, the config asks for {ours}")
        load_weights(self.model, ck["model"], grow_head=grow)
        if theirs["toc_range"] != ours["toc_range"]:
            state = retarget_toc(self.model.state_dict(), self.model.channels, theirs["toc_range"],
                                 ours["toc_range"])
            self.model.load_state_dict(state)

    def payload(self, streams: dict, skipped: int) -> dict[str, Any]:
        return {"model": self.model.state_dict(), "model_config": to_dict(self.cfg.model),
                "config": to_dict(self.cfg), "step": self.step,
                "train_size": [self.cfg.height, self.cfg.width],
                "optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
                "scaler": self.scaler.state_dict(), "skipped": skipped,
                "data": {"streams": {str(k): list(v) for k, v in streams.items()},
                         "workers": max(self.workers, 1), "world": self.d.world},
                "val_scans": sorted(self.val_scans), "metrics": self.metrics, "train_s": self.train_s,
                "versions": {"torch": str(torch.__version__)}}

    def checkpoint(self) -> None:
        streams = gather_streams(self.streams, self.d)
        skipped = total_over_ranks(self.skipped, self.d)
        if self.d.rank == 0:
            save_checkpoint(self.out / "last.ckpt", self.payload(streams, skipped))

    def validation(self, net: torch.nn.Module) -> None:
        if not self.val_scans:  # val_scans=[]: no held-out data, nothing to validate on
            return
        if self.d.rank == 0:
            m, picture = validate(net, self.spec(False), self.cfg.val_max_samples,
                                  min(self.workers, 2), self.d.device, self.amp, self.cfg.loss,
                                  self.box)
            m.update(step=self.step, samples_seen=self.step * self.cfg.batch_size * self.d.world,
                     train_s=self.train_s, cpu_cores=os.cpu_count(),
                     toc_box_m=list(self.box), val_scans=sorted(self.val_scans),
                     train_skipped=self.skipped, bad_shards=self.bad_shards, train_shards=len(self.urls))
            self.metrics = m = finite_json(m)
            write_json_atomic(self.out / "metrics.json", {"metrics": m, "config": to_dict(self.cfg)}, default=float)
            with open(self.out / "metrics.jsonl", "a") as f:
                f.write(json.dumps(m, allow_nan=False, default=float) + "\n")
            if picture is not None:
                save_png(self.out / "grids" / f"step_{self.step:06d}.png", picture)
                if self.tb is not None:
                    self.tb.add_image("val/grid", picture, self.step, dataformats="HWC")
            if self.tb is not None:
                for k, v in m.items():
                    if isinstance(v, (int, float)):
                        self.tb.add_scalar(f"val/{k}", v, self.step)
        if self.d.world > 1:
            dist.barrier()




def _due(step: int, every: int, last: int) -> bool:
    return step == last or (every > 0 and step % every == 0)


def check_size(cfg: TrainConfig) -> None:
    """ValueError before any work when the training size does not fit the network's stride."""
    m = 2 ** len(cfg.model.widths)
    for key in ("width", "height"):
        v = getattr(cfg, key)
        if isinstance(v, bool) or not isinstance(v, int) or v < m or v % m:
            near = max(m, round(v / m) * m) if isinstance(v, (int, float)) and not isinstance(v, bool) else m
            raise ValueError(f"{key}={v!r}: training sizes must be multiples of {m} (the network's stride, "
                             f"2^len(model.widths)), e.g. {key}={near}")


def train(cfg: TrainConfig) -> dict[str, Any]:
    """Train (or resume) as configured; returns the last validation metrics."""
    check_size(cfg)
    d = init_dist(cfg.device)
    run = Run(cfg, d)
    ckpt = run.out / "last.ckpt"
    if cfg.resume and ckpt.is_file():
        run.resume(ckpt)
        if d.rank == 0:
            log.info("resumed from %s at step %d", ckpt, run.step)
    elif cfg.init:
        run.start_from(Path(cfg.init))
        if d.rank == 0:
            log.info("starting from the weights of %s", cfg.init)
    if run.step >= run.steps or (cfg.stop_at is not None and run.step >= cfg.stop_at):
        if d.rank == 0:
            log.info("%s is already at step %d >= %d: nothing to do", ckpt, run.step, run.steps)
        return run.metrics
    if d.rank == 0:
        run.out.mkdir(parents=True, exist_ok=True)
        run.tb = SummaryWriter(str(run.out / "tb"))
        log.info("training %d parameters on %s x%d, %d shards, val scans %s",
                 count_parameters(run.model), d.device, d.world, len(run.urls),
                 sorted(run.val_scans) or "none (no validation)")
    net = run.model
    if d.world > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            run.model, device_ids=[d.device.index] if d.device.type == "cuda" else None)
    try:
        _loop(run, net)
    finally:
        if run.tb is not None:
            run.tb.close()
    if run.bad_shards and d.rank == 0:
        log.warning("trained without %d unreadable shards: %s", len(run.bad_shards), ", ".join(run.bad_shards))
    return run.metrics


def _loop(run: Run, net: torch.nn.Module) -> None:
    cfg, d = run.cfg, run.d
    w = max(run.workers, 1)
    stream = TrainStream(run.spec(True), d.rank, d.world, run.workers, run.streams,
                         rotation=run.step % w)
    loader = DataLoader(stream, batch_size=None, num_workers=run.workers,
                        pin_memory=d.device.type == "cuda")
    t0 = time.monotonic()
    bar = tqdm(total=run.steps, initial=run.step, desc="train", disable=d.rank != 0,
               dynamic_ncols=True)
    run.model.train()
    tick = time.monotonic()
    for batch in loader:
        run.streams[batch["stream"]] = (batch["epoch"], batch["pos"])
        run.skipped += batch["skipped"]
        batch = to_device(batch, d.device)
        with autocast(d.device, run.amp):
            out = net(batch["image"].contiguous(memory_format=run.layout))
        loss, terms = total_loss(out, batch, cfg.loss)
        run.opt.zero_grad(set_to_none=True)
        run.scaler.scale(loss).backward()
        if cfg.optim.grad_clip > 0:
            run.scaler.unscale_(run.opt)
            torch.nn.utils.clip_grad_norm_(run.model.parameters(), cfg.optim.grad_clip)
        run.scaler.step(run.opt)
        run.scaler.update()
        run.sched.step()
        run.step += 1
        now = time.monotonic()
        run.train_s, tick = run.train_s + (now - tick), now
        bar.update(1)
        if run.step % cfg.log_every == 0 or run.step == run.steps:
            skipped = total_over_ranks(run.skipped, d)
            bar.set_postfix(loss=f"{float(loss.detach()):.3f}", skipped=skipped)
            if run.tb is not None:
                run.tb.add_scalar("train/loss", float(loss.detach()), run.step)
                run.tb.add_scalar("train/lr", run.sched.get_last_lr()[0], run.step)
                run.tb.add_scalar("train/skipped", skipped, run.step)
                for k, v in terms.items():
                    run.tb.add_scalar(f"train/{k}", v, run.step)
        over = cfg.budget_s is not None and true_on_any_rank(time.monotonic() - t0 > cfg.budget_s, d)
        interrupted = cfg.stop_at is not None and run.step >= cfg.stop_at
        if _due(run.step, cfg.val_every, run.steps) or (over and not interrupted):
            run.validation(run.model)
        if _due(run.step, cfg.ckpt_every, run.steps) or over or interrupted:
            run.checkpoint()
        tick = time.monotonic()  # validation and checkpoints do not count as training time
        if run.step >= run.steps or over or interrupted:
            if over and d.rank == 0:
                log.info("time budget of %.0f s spent at step %d; run again to continue",
                         cfg.budget_s, run.step)
            break
    bar.close()


def train_from_dict(values: dict[str, Any], overrides: Optional[dict] = None) -> dict[str, Any]:
    """Convenience for scripts/tests: plain dict (+ overrides) -> :func:`train`."""
    return train(from_dict(TrainConfig, {**values, **(overrides or {})}))
