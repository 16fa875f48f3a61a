"""Wall-clock and CPU seconds per named stage."""
from __future__ import annotations

import time
from contextlib import contextmanager


class StageTimer:
    """Accumulates ``{stage: {"wall_s": .., "cpu_s": ..}}``; use ``with timer("name"): ...``."""

    def __init__(self):
        self.stages: dict[str, dict[str, float]] = {}

    @contextmanager
    def __call__(self, name: str):
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            rec = self.stages.setdefault(name, {"wall_s": 0.0, "cpu_s": 0.0})
            rec["wall_s"] += time.perf_counter() - w0
            rec["cpu_s"] += time.process_time() - c0

    def total(self, prefix: str = "") -> dict[str, float]:
        """Summed wall and CPU seconds of the stages whose name starts with ``prefix``."""
        sel = [v for k, v in self.stages.items() if k.startswith(prefix)]
        return {"wall_s": sum(v["wall_s"] for v in sel), "cpu_s": sum(v["cpu_s"] for v in sel)}

    def as_dict(self) -> dict:
        return {"stages": self.stages, "total": self.total()}
