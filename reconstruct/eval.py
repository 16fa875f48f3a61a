"""``python -m reconstruct.eval scene=DIR``: score every recon/METHOD/mesh.ply against mesh.obj.

Writes ``recon/METHOD/metrics.json`` (mesh metrics of :func:`foot.geometry.metrics.evaluate`, plus
the oriented point cloud's accuracy when ``points.ply`` exists) and prints a table.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from foot.config import from_dict
from foot.config_hydra import hydra_main
from foot.errors import cli_errors
from foot.io.atomic import write_json_atomic
from foot.io import mesh_io
from foot.geometry.metrics import EvalSettings, evaluate
from foot.scene.folder import Scene

from .run import point_metrics


@dataclass(frozen=True)
class EvalConfig(EvalSettings):
    """``python -m reconstruct.eval``: what to score, and how (:class:`foot.geometry.metrics.EvalSettings`:
    ``cut``, ``n``, ``seed``, the paper's protocol)."""

    scene: str = "data/scene"
    """Scene folder (its recon/METHOD/mesh.ply are scored against its mesh.obj)."""
    methods: Optional[tuple] = None
    """The recon/METHOD folders to score (a list or a comma-separated string); None = every one."""

    def method_list(self) -> Optional[list]:
        """``methods`` as a list of names (None: every method)."""
        if isinstance(self.methods, str):
            return [m.strip() for m in self.methods.split(",") if m.strip()]
        return list(self.methods) if self.methods else None


def score_scene(cfg: EvalConfig) -> dict:
    """{method: metrics} for the reconstructions of the scene ``cfg.scene`` (see module doc)."""
    scene = Scene(cfg.scene)
    gt = scene.gt_mesh()
    if gt is None:
        raise FileNotFoundError(f"{scene.folder}: no ground truth mesh.obj / mesh.ply")
    recon = scene.folder / "recon"
    found = sorted(p.name for p in recon.glob("*") if (p / "mesh.ply").is_file()) if recon.is_dir() else []
    methods = cfg.method_list() or found
    missing = [m for m in methods if m not in found]
    if missing or not methods:
        raise FileNotFoundError(f"{recon}: no mesh.ply for {missing or 'any method'} (found {found})")
    out = {}
    for m in methods:
        d = recon / m
        metrics = {"mesh": evaluate(mesh_io.load_mesh(d / "mesh.ply"), gt, cut=cfg.cut, n=cfg.n, seed=cfg.seed)}
        if (d / "points.ply").is_file():
            pts, nrm = mesh_io.load_points_ply(d / "points.ply")
            if nrm is not None:
                metrics["points"] = point_metrics(pts, nrm, gt)
        write_json_atomic(d / "metrics.json", metrics)
        out[m] = metrics
    return out


def format_table(scores: dict) -> str:
    """Paper-style table: chamfer (mm) and normal (deg) mean / median / RMSE per method."""
    head = f"{'method':<10} {'chamfer mean':>12} {'median':>8} {'rmse':>8} {'normal mean':>12} {'median':>8} {'rmse':>8}"
    rows = [head, "-" * len(head)]
    for m, s in scores.items():
        c, a = s["mesh"]["chamfer_mm"], s["mesh"]["normal_deg"]
        rows.append(f"{m:<10} {c['mean']:>12.3f} {c['median']:>8.3f} {c['rmse']:>8.3f} "
                    f"{a['mean']:>12.2f} {a['median']:>8.2f} {a['rmse']:>8.2f}")
    return "\n".join(rows)


def task(config: dict) -> None:
    """Score the scene of a resolved config and print the table; bad input -> one error line."""
    with cli_errors(KeyError):
        scores = score_scene(from_dict(EvalConfig, config))
    print(format_table(scores))


def main() -> None:
    """``conf/reconstruct_eval.yaml`` (hydra's settings) over :class:`EvalConfig`."""
    hydra_main("reconstruct_eval", EvalConfig, task, check=lambda c: from_dict(EvalConfig, c))


if __name__ == "__main__":
    main()
