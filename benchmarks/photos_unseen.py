"""The photos command on scenes nothing was tuned on: does it end with a mesh, pose the
photos, name the foot and measure its length?

``python -m benchmarks.photos_unseen [scenes=10] [seed=7000] [views=[8,15]] [spp=4]
[ckpt=...] [out=outputs/bench/photos_unseen] [fresh=false]``

Scene i (seed ``seed + i``, never used by training, validation or another benchmark): the
held-out scans scan_06 / scan_07, left and right feet in turn, an A4 sheet or a US Letter one,
a random floor (procedural or a held-out floor photo, ``cache/textures/heldout`` when
``make textures`` made it), a random HDRI or sky, 8-15 views at 480x640 (Blender,
``synth.scene``). Its photos are written as JPEGs (quality 90) without cameras and given to
``python -m pipeline.photos board=SHEET``. Per scene the table shows: whether it ended with a
mesh (else the command's error line), photos posed, how many of them are within 1 deg and 5 mm and the
largest rotation and centre errors (after the similarity of the camera centres onto the true
ones, refitted without the views it leaves far off) and the scale error of that similarity, the side named against the true one, the foot length against the true mesh's
(measured the same way) with the one-sigma error bar the command reports beside it (about 68 %
of the scenes should fall within theirs), and the chamfer of the mesh against the true mesh beside that of the
calibrated run (the same predictions with the true cameras, ``python -m reconstruct``).

Targets (issue 24): >= 9 of 10 end with a mesh, the side right in all, length within 2 mm
median and 4 mm max, rotation <= 1 deg and centre <= 5 mm on every posed view.
Written: ``out/table.md``, ``out/results.json`` and ``out/records.json`` (every method's
measurements of every scene, the measurement benchmark's rows, for its ``more_records=``);
scenes and runs are cached under ``out``
(``fresh=true`` redoes the runs, not the renders).
"""
from __future__ import annotations

import json
import shutil
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from benchmarks.measurements import command, truth_of
from benchmarks.poses import angle_deg
from foot.config import from_cli
from foot.geometry.metrics import evaluate
from foot.io import mesh_io
from foot.scene.folder import Scene
from pipeline.photos_config import PhotosConfig
from reconstruct.similarity import umeyama

HELD_OUT_SCANS = ("scan_06", "scan_07")
HELD_OUT_TEXTURES = Path("cache/textures/heldout")


@dataclass(frozen=True)
class UnseenConfig:
    """scenes: how many; seed: scene i renders with seed + i; views: (min, max) photos per
    scene; spp: Cycles samples (denoised); ckpt: the predictor (None: the shipped one);
    method: the photos command's method (its default), whose mesh the chamfer scores; out: scenes, runs and tables; fresh: run the photos
    command again on cached scenes; only: the names of the scenes to score (empty = all; each
    scene keeps the spec it has among all ``scenes``)."""
    scenes: int = 10
    seed: int = 7000
    views: tuple[int, int] = (8, 15)
    spp: int = 4
    ckpt: str | None = None
    method: str = PhotosConfig.method
    out: str = "outputs/bench/photos_unseen"
    fresh: bool = False
    only: tuple[str, ...] = ()

    def validate(self) -> None:
        if self.scenes < 1:
            raise ValueError(f"scenes must be >= 1, got {self.scenes}")
        if not 3 <= self.views[0] <= self.views[1]:
            raise ValueError(f"views must be (min, max) with 3 <= min <= max, got {list(self.views)}")


def scene_spec(cfg: UnseenConfig, i: int) -> dict:
    """Scan, side, sheet, seed and views of scene ``i`` (both sides and sheets in turn)."""
    seed = cfg.seed + i
    rng = np.random.default_rng(seed)
    return {"name": f"s{seed}", "seed": seed, "scan": HELD_OUT_SCANS[int(rng.integers(2))],
            "side": ("left", "right")[i % 2], "sheet": ("a4", "letter")[(i // 2) % 2],
            "views": int(rng.integers(cfg.views[0], cfg.views[1] + 1))}


def render_scene(cfg: UnseenConfig, spec: dict) -> Path:
    """The rendered scene folder (cached) and its bare JPEG photos in ``photos/``."""
    scene = Path(cfg.out) / "scenes" / spec["name"]
    if not (scene / "cameras.json").is_file():
        print(f"rendering {scene} ({spec['views']} views, {spec['scan']} {spec['side']}, {spec['sheet']}) ...",
              flush=True)
        floors = [f"texture_dir={HELD_OUT_TEXTURES}"] if HELD_OUT_TEXTURES.is_dir() else []
        command("synth.scene", f"out={scene}", f"views={spec['views']}", "width=480", "height=640",
                f"spp={cfg.spp}", f"scan={spec['scan']}", f"side={spec['side']}", f"seed={spec['seed']}",
                f"sheet={spec['sheet']}", *floors)
    photos = scene / "photos"
    if not photos.is_dir():
        tmp = scene / "photos.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        for png in sorted((scene / "rgb").glob("*.png")):
            Image.open(png).convert("RGB").save(tmp / f"{png.stem}.jpg", quality=90)
        tmp.rename(photos)
    return scene


def run_photos(cfg: UnseenConfig, spec: dict, scene: Path) -> tuple[Path, str | None]:
    """The photos command's out folder and its error line (None when it ended well)."""
    run = Path(cfg.out) / "runs" / spec["name"]
    done = run / "photos.json"
    if done.is_file() and not cfg.fresh:
        return run, None
    ckpt = [f"ckpt={cfg.ckpt}"] if cfg.ckpt else []
    try:
        command("pipeline.photos", f"images={scene / 'photos'}", f"out={run}", f"board={spec['sheet']}",
                f"method={cfg.method}", *ckpt)
    except RuntimeError as e:
        return run, str(e).split("failed: ", 1)[-1]
    return run, None


def calibrated_chamfer(cfg: UnseenConfig, scene: Path, run: Path) -> float:
    """Chamfer (mean, mm) of the calibrated run: the photos run's predictions, true cameras."""
    cal = run.parent / f"{run.name}_calibrated"
    mesh = cal / "recon" / cfg.method / "mesh.ply"
    if not mesh.is_file() or cfg.fresh:
        shutil.rmtree(cal, ignore_errors=True)
        shutil.copytree(scene, cal, ignore=shutil.ignore_patterns("recon", "pred", "photos", "oracle"))
        (cal / "pred").mkdir()
        for exr in list((run / "pred").glob("*.exr")) + list((run / "unregistered").glob("*.exr")):
            shutil.copy(exr, cal / "pred" / exr.name)
        command("reconstruct", f"scene={cal}", f"method={cfg.method}", "inputs=pred")
    return evaluate(mesh_io.load_mesh(mesh), mesh_io.load_mesh(scene / "mesh.obj"))["chamfer_mm"]["mean"]


def view_errors(got: dict, truth: dict) -> tuple[dict, dict, tuple]:
    """Per posed view: rotation (deg) and centre (mm) error after the similarity of the camera
    centres onto the true ones, refitted once on the views within 3x the median centre error
    (at least 10 mm) so one view posed the wrong way round does not tilt the others; and the
    similarity's scale error (%), and its rigid part (R, t) that takes the photos' frame to
    the scene's."""
    names = sorted(got)
    C, T = np.array([got[n].center for n in names]), np.array([truth[n].center for n in names])
    keep = np.ones(len(names), bool)
    for _ in range(2):
        s, R, t = umeyama(C[keep], T[keep])
        centre = np.linalg.norm(s * C @ R.T + t - T, axis=1)
        keep = centre <= max(0.010, 3 * np.median(centre))
    rot = {n: angle_deg(got[n].R @ R.T, truth[n].R) for n in names}
    rigid = (R, T[keep].mean(0) - C[keep].mean(0) @ R.T)
    return rot, dict(zip(names, 1e3 * centre)), (100 * abs(1 / s - 1), rigid)


def score_scene(cfg: UnseenConfig, spec: dict) -> dict:
    """One table row (see module doc)."""
    scene = render_scene(cfg, spec)
    world = json.loads((scene / "scene.json").read_text())
    row = {**spec, "floor": world["floor"]["kind"], "world": Path(str(world["world"].get("path", "sky"))).stem}
    run, error = run_photos(cfg, spec, scene)
    true_values = truth_of(scene)["values"]
    true_length = true_values["length_mm"]
    row.update(mesh=error is None, error=error, true_length_mm=true_length, truth_mm=true_values)
    if error is not None:
        return row
    got = json.loads((run / "photos.json").read_text())
    measured = json.loads((run / "measurements.json").read_text())  # the command's own, every method's
    posed = {c.name: c for c in Scene(run).cameras()}
    truth = {c.name: c for c in Scene(scene).cameras()}
    rot, centre, (scale_pct, (R, t)) = view_errors(posed, truth)
    good = sum(rot[n] <= 1.0 and centre[n] <= 5.0 for n in rot)
    v, f = mesh_io.load_mesh(run / "recon" / cfg.method / "mesh.ply")
    chamfer = evaluate((v @ R.T + t, f), mesh_io.load_mesh(scene / "mesh.obj"))["chamfer_mm"]["mean"]
    row.update(posed=len(posed), good_views=good, rotation_deg=max(rot.values()), centre_mm=max(centre.values()),
               rotation_median_deg=float(np.median(list(rot.values()))), scale_pct=scale_pct, side_got=got["side"],
               side_source=got.get("side_source"), length_mm=got["length_mm"],
               length_error_mm=got["length_mm"] - true_length, length_bar_mm=measured.get("error_bars_mm", {}).get("length_mm"),
               methods_mm=measured.get("methods", {}), chamfer_mm=chamfer,
               chamfer_calibrated_mm=calibrated_chamfer(cfg, scene, run), seconds=got["seconds"])
    return row


def table(rows: list[dict]) -> list[str]:
    """Markdown lines: one row per scene and a summary against the targets."""
    lines = ["| scene | scan | side | sheet | floor | light | mesh | posed | within 1 deg / 5 mm | rot max (deg) | centre max (mm) | "
             "scale (%) | side named | length err +- bar (mm) | chamfer (mm) | calibrated (mm) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        head = f"| {r['name']} | {r['scan']} | {r['side']} | {r['sheet']} | {r['floor']} | {r['world']} "
        if not r["mesh"]:
            why = r["error"].split(" (log: ")[0].removeprefix("error: ")
            lines.append(head + f"| no: {why} | - | - | - | - | - | - | - | - | - |")
            continue
        lines.append(head + f"| yes | {r['posed']}/{r['views']} | {int(r['good_views'])} | {r['rotation_deg']:.2f} | {r['centre_mm']:.1f} | "
                     f"{r['scale_pct']:.2f} | {r['side_got']} ({r['side_source']}) | {r['length_error_mm']:+.1f} +- {_bar(r)} | "
                     f"{r['chamfer_mm']:.2f} | {r['chamfer_calibrated_mm']:.2f} |")
    ok = [r for r in rows if r["mesh"]]
    err = np.abs([r["length_error_mm"] for r in ok]) if ok else np.array([np.nan])
    lines += ["", f"ended with a mesh: {len(ok)} / {len(rows)} (target >= 90 %); "
              f"side right: {sum(r['side_got'] == r['side'] for r in ok)} of the {len(ok)} that ended (target all); "
              f"length error median {np.median(err):.1f} mm, max {np.max(err):.1f} mm (targets 2 / 4), "
              f"within its error bar in {_within_bar(ok)}; "
              f"posed views within 1 deg and 5 mm: {int(sum(r['good_views'] for r in ok))} of {sum(r['posed'] for r in ok)}; "
              f"rotation max {max([r['rotation_deg'] for r in ok], default=np.nan):.2f} deg (target 1); "
              f"centre max {max([r['centre_mm'] for r in ok], default=np.nan):.1f} mm (target 5)"]
    return lines


def records(rows: list[dict]) -> list[dict]:
    """The measurement benchmark's rows (``benchmarks.measurements``' ``records.json``: scene,
    cameras, inputs, method, key, value, truth) of every method's mesh of every scene that
    ended, so ``benchmarks.measurements more_records=[OUT/records.json]`` calibrates on them too."""
    out = []
    for r in rows:
        for method, values in r.get("methods_mm", {}).items():
            out += [{"scene": f"{r['scan']}_{r['side']}_{r['name']}", "cameras": "sheet", "inputs": "pred",
                     "method": method, "key": k, "value": v, "truth": r["truth_mm"][k], "sigma": None}
                    for k, v in values.items()]
    return out


def _bar(row: dict) -> str:
    """The length's one-sigma error bar as the photos command reports it, or '?' (older runs)."""
    return "?" if row.get("length_bar_mm") is None else f"{row['length_bar_mm']:.1f}"


def _within_bar(rows: list[dict]) -> str:
    """'k of n' scenes whose length error is within its one-sigma bar (target about 68 %)."""
    have = [r for r in rows if r.get("length_bar_mm") is not None]
    return f"{sum(abs(r['length_error_mm']) <= r['length_bar_mm'] for r in have)} of {len(have)} (target 68 %)"


def main(argv: list[str] | None = None) -> None:
    cfg = from_cli(UnseenConfig, sys.argv[1:] if argv is None else argv, __doc__)
    cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(cfg.scenes):
        spec = scene_spec(cfg, i)
        if not cfg.only or spec["name"] in cfg.only:
            rows.append(score_scene(cfg, spec))
        print(table(rows[-1:])[2], flush=True)
    lines = table(rows)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps({"config": asdict(cfg), "rows": rows}, indent=1,
                                                   default=lambda o: o.item() if hasattr(o, "item") else str(o)))
    (out / "records.json").write_text(json.dumps(records(rows), indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
