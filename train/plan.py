"""What a training run reads: its shard folders, the shards it leaves out as unreadable, the
held-out scans it validates on and the number of steps."""
from __future__ import annotations

import logging
import math
from pathlib import Path

from foot.io.shards import shard_tars, shard_urls
from train.config import TrainConfig
from train.data import list_scans, split_scans

log = logging.getLogger(__name__)


def train_folders(cfg: TrainConfig) -> list[str]:
    """The folders of training shards: ``cfg.data`` then each of ``cfg.more_data``."""
    return [cfg.data, *cfg.more_data]


def bad_shards(cfg: TrainConfig, good: list[str]) -> list[str]:
    """Paths of the shard tars in the training folders that are not among the readable ``good``
    (no index, truncated, empty); ValueError when they are more than ``cfg.max_bad_fraction``."""
    folders = train_folders(cfg)
    good_set = {str(Path(u)) for u in good}
    tars = [str(Path(f) / t) for f in folders for t in shard_tars(f)]
    bad = [t for t in tars if t not in good_set]
    total = len(good) + len(bad)
    where = ", ".join(folders)
    if bad:
        log.warning("%d of %d shards in %s are unreadable and left out: %s", len(bad), total, where,
                    ", ".join(bad[:10]) + (" ..." if len(bad) > 10 else ""))
    if total and len(bad) / total > cfg.max_bad_fraction:
        raise ValueError(f"{len(bad)} of {total} shards in {where} are unreadable ({', '.join(bad[:5])}), "
                         f"more than max_bad_fraction={cfg.max_bad_fraction}")
    return bad


def plan_run(cfg: TrainConfig, world: int) -> tuple[list[str], list[str], frozenset, int]:
    """Training shard urls, validation shard urls, held-out scans and the number of steps."""
    urls = []
    for folder in train_folders(cfg):
        found = shard_urls(folder)
        if not found:
            raise FileNotFoundError(f"no complete shards (shard-*.tar + index) in {folder}")
        urls += found
    counts = list_scans(urls)
    if cfg.val_data:
        val_urls = shard_urls(cfg.val_data)
        if not val_urls:
            raise FileNotFoundError(f"val_data={cfg.val_data}: no complete shards (shard-*.tar + index)")
        val_counts = list_scans(val_urls)
        val = frozenset(cfg.val_scans if cfg.val_scans is not None else val_counts)
        unknown = sorted(val - set(val_counts))
        if unknown:
            raise ValueError(f"val_scans {unknown} not in val_data={cfg.val_data} (scans: {sorted(val_counts)})")
    else:
        val_urls, val = urls, split_scans(counts, cfg.val_scans)
    steps = cfg.steps
    if cfg.epochs is not None:
        n_train = sum(c for s, c in counts.items() if s not in val)
        steps = max(1, math.ceil(cfg.epochs * n_train / (cfg.batch_size * world)))
    return urls, val_urls, val, steps
