"""``python -m reconstruct.eval scene=DIR``: score every recon/METHOD/mesh.ply against mesh.obj.

Writes ``recon/METHOD/metrics.json`` (mesh metrics of :func:`foot.metrics.evaluate`, plus
the oriented point cloud's accuracy when ``points.ply`` exists) and prints a table.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from foot.atomic import write_json_atomic
from foot import mesh_io
from foot.metrics import evaluate
from foot.scene import Scene

from .run import point_metrics


@dataclass(frozen=True)
class EvalConfig:
    """scene: the scene folder; methods: the recon/METHOD folders to score (None: every one;
    a list or a comma-separated string); cut: metres above the floor kept; n: samples per
    mesh; seed: of the sampling."""
    scene: str = "data/scene"
    methods: Optional[tuple] = None
    cut: float = 0.10
    n: int = 10000
    seed: int = 0

    def method_list(self) -> Optional[list]:
        """``methods`` as a list of names (None: every method)."""
        if isinstance(self.methods, str):
            return [m.strip() for m in self.methods.split(",") if m.strip()]
        return list(self.methods) if self.methods else None


def score_scene(folder, methods=None, cut: float = 0.10, n: int = 10000, seed: int = 0) -> dict:
    """{method: metrics} for the reconstructions of scene ``folder`` (see module doc)."""
    scene = Scene(folder)
    gt = scene.gt_mesh()
    if gt is None:
        raise FileNotFoundError(f"{scene.folder}: no ground truth mesh.obj / mesh.ply")
    recon = scene.folder / "recon"
    found = sorted(p.name for p in recon.glob("*") if (p / "mesh.ply").is_file()) if recon.is_dir() else []
    methods = list(methods) if methods else found
    missing = [m for m in methods if m not in found]
    if missing or not methods:
        raise FileNotFoundError(f"{recon}: no mesh.ply for {missing or 'any method'} (found {found})")
    out = {}
    for m in methods:
        d = recon / m
        metrics = {"mesh": evaluate(mesh_io.load_mesh(d / "mesh.ply"), gt, cut=cut, n=n, seed=seed)}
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
    from foot.config import from_dict
    from foot.errors import cli_errors

    with cli_errors(KeyError):
        c = from_dict(EvalConfig, config)
        scores = score_scene(c.scene, c.method_list(), c.cut, c.n, c.seed)
    print(format_table(scores))


def main() -> None:
    """``conf/reconstruct_eval.yaml`` (hydra's settings) over :class:`EvalConfig`'s defaults."""
    from foot.config import from_dict, hydra_main, to_dict

    hydra_main("reconstruct_eval", to_dict(EvalConfig()), task, check=lambda c: from_dict(EvalConfig, c))


if __name__ == "__main__":
    main()
