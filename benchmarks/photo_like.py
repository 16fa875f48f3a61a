"""The predictor on photo-like held-out renders, through ``train.predict``'s full path.

    python -m benchmarks.photo_like [ckpts=[A,B]] [turns=[1,4]] [n=32] [out=DIR]

Renders (once, then reused) the held-out scans scan_06 and scan_07 with the held-out floor
photos (``make textures``: cache/textures/heldout; never trained on), run seeds no training
set uses, the camera anywhere a person holds a phone (roll over the whole circle, standing
views, 25-55 cm, no foot framing), a bare or clothed leg up past the frame, HDRI or sky
light with extra lamps, at 480x640 and at a 3:4 phone frame of 768x1024; and a set at
480x640 with an A4 or Letter sheet under the foot (the photos command's scenes). Each checkpoint is
scored with each number of test-time turns on every image at its full size (mask IoU, TOC
and normal errors, sigma coverage, footedness from the network's head and from the
predicted TOC map's orientation, :func:`foot.geometry.toc.handedness`), plus the quarter-turn spread of mask IoU per
image of the plain network (turn the photo, predict, turn back), the IoU of the paper head's
sheet against the ``paper`` label (renders made before the label existed: ``python -m
synth.relabel folder=DIR``; nan without the head or the label), and the seconds per image.
Prints a table; writes ``OUT/table.md``, ``OUT/results.json`` and a picture grid per checkpoint
``OUT/grid_NAME.png`` (input, predicted mask, TOC, normals, TOC error on the foot).
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from benchmarks.train_quality import samples
from foot.config import from_cli, from_dict
from foot.errors import cli_errors
from foot.model.numpy_model import default_model
from foot.geometry.toc import TocDecoder, handedness
from train.checkpoint import load_checkpoint, model_from_checkpoint
from train.config import TrainConfig
from train.loop import template_box
from train.metrics import MetricAccumulator
from train.inference import crop_setting, predict_raw
from train.viz import grid, save_png, to_u8

HELD_OUT_SCANS = ("scan_06", "scan_07")


@dataclass(frozen=True)
class PhotoBenchArgs:
    """ckpts: checkpoints to score; turns: test-time turn settings to score each with;
    n: samples per image size; sizes: (width, height) pairs; seed: render seed of the first
    size (the next sizes take seed + 1, ...; training sets use seeds below 1000);
    data: where the renders are kept; textures: held-out floor photos; out: results;
    spread: also measure the plain network's quarter-turn spread (4 more passes per image);
    grid_rows: images in each picture grid; sheet_n, sheet_seed: a set of ``sheet_n``
    photo-like renders at the first size with a sheet of paper under the foot in every one
    (what the photos command meets; 0 = none); only: names of the sets to score (empty =
    all: "photo-like", "on a sheet" and each upright folder's name); upright: shard folders scored apart, as a further
    set (e.g. the upright held-out renders of the README's full-frame numbers; missing ones
    are skipped)."""
    ckpts: tuple[str, ...] = ("models/foot_predictor.ckpt",)
    turns: tuple[str, ...] = ("1", "4", "4 best")
    n: int = 32
    sizes: tuple[tuple[int, int], ...] = ((480, 640), (768, 1024))
    seed: int = 9100
    data: str = "outputs/bench/photo_like/data"
    textures: str = "cache/textures/heldout"
    out: str = "outputs/bench/photo_like"
    spread: bool = True
    grid_rows: int = 6
    sheet_n: int = 32
    sheet_seed: int = 9200
    only: tuple[str, ...] = ()
    upright: tuple[str, ...] = ("data/heldout640_old",)


def render(folder: Path, size: tuple[int, int], n: int, seed: int, textures: str, sheet: float = 0.0) -> None:
    """Held-out photo-like shards of ``n`` samples at ``size`` in ``folder`` (kept when done),
    a sheet of paper under the foot with probability ``sheet``."""
    if (folder / "dataset.json").is_file() and list(folder.glob("shard-*.tar")):
        return
    w, h = size
    cmd = [sys.executable, "-m", "synth.dataset", f"out={folder}", f"n={n}", f"shard_size={n}",
           f"width={w}", f"height={h}", "spp=2", f"seed={seed}", f"scan_ids=[{','.join(HELD_OUT_SCANS)}]",
           f"texture_dir={textures}", "camera.framing=null", "camera.views_per_scene=2",
           "appearance.photo_floor_prob=1.0", "appearance.leg_prob=1.0", "appearance.trouser_prob=0.3",
           f"appearance.sheet_prob={sheet}", "workers=0"]
    print("rendering:", " ".join(cmd[1:]), flush=True)
    subprocess.run(cmd, check=True)


def iou(prob: torch.Tensor, mask: torch.Tensor) -> float:
    p, g = prob > 0.5, mask > 0.5
    union = int((p | g).sum())
    return int((p & g).sum()) / union if union else float("nan")


@torch.no_grad()
def score(ckpt_path: str, folders: list[Path], turns: int, spread: bool, rows: int,
          mode: str = "fuse") -> tuple[dict, np.ndarray]:
    """Metrics of one checkpoint at one turn setting over ``folders``, and its grid."""
    ckpt = load_checkpoint(ckpt_path)
    model = model_from_checkpoint(ckpt, ckpt_path).eval()
    acc = MetricAccumulator(template_box(from_dict(TrainConfig, ckpt["config"])))
    crop, long_side, cpu = crop_setting(ckpt, None), max(ckpt["train_size"]), torch.device("cpu")
    decoder = TocDecoder(default_model())
    spreads, ious, seconds, pictures, oriented = [], [], 0.0, [], []
    for folder in folders:
        for img, lab, _ in samples(str(folder), set(HELD_OUT_SCANS)):
            t0 = time.perf_counter()
            out = predict_raw(model, img, long_side, cpu, crop=crop, turns=turns, turn_mode=mode)
            seconds += time.perf_counter() - t0
            acc.add(out, lab)
            ious.append(iou(torch.sigmoid(out["mask_logit"]), lab["mask"]))
            if "left" in lab:
                oriented.append(orientation_right(out, float(lab["left"]), decoder))
            if spread and turns == 1:
                spreads.append(turn_spread(model, img, lab["mask"], long_side, crop))
            if len(pictures) < rows:
                pictures.append(picture_row(img, out, lab))
    m = {**acc.result(), "iou_per_image_median": float(np.nanmedian(ious)), "n_images": len(ious),
         "seconds_per_image": seconds / max(len(ious), 1), "turns": turns if turns == 1 else f"{turns} {mode}",
         "step": int(ckpt["step"]), "side_orientation_accuracy": float(np.nanmean(oriented or [np.nan]))}
    if spreads:
        m.update(turn_spread_median=float(np.nanmedian(spreads)), turn_spread_mean=float(np.nanmean(spreads)))
    return m, grid(pictures)


def orientation_right(out: dict, left: float, decoder: TocDecoder) -> float:
    """1.0 when the predicted TOC map's orientation (foot.geometry.toc.handedness over the predicted
    mask) names the true side, 0.0 when it names the other, NaN without foot pixels."""
    fg = (torch.sigmoid(out["mask_logit"][0, 0]) > 0.5).numpy()
    p, _ = handedness(out["toc"][0].clamp(0, 1).permute(1, 2, 0).numpy(), fg, decoder)
    return np.nan if p is None else float((p > 0.5) == (left > 0.5))


def turn_spread(model, img, mask, long_side, crop) -> float:
    """max - min over the four quarter turns of the image's mask IoU (plain network); NaN for
    an image without foot pixels in label or predictions."""
    vals = []
    for k in range(4):
        out = predict_raw(model, torch.rot90(img, k, dims=(2, 3)), long_side, torch.device("cpu"), crop=crop)
        vals.append(iou(torch.rot90(torch.sigmoid(out["mask_logit"]), -k, dims=(2, 3)), mask))
    return float(np.nanmax(vals) - np.nanmin(vals))


def picture_row(img, out, lab, width: int = 192) -> list[np.ndarray]:
    """input, predicted mask, TOC, normals, TOC error (0..0.1 TOC units, grey) at ``width``."""
    hwc = lambda t: t[0].permute(1, 2, 0).float().numpy()  # noqa: E731
    prob = torch.sigmoid(out["mask_logit"])[0, 0].numpy()
    fg = (prob > 0.5)[..., None]
    err = np.linalg.norm(hwc(out["toc"]) - hwc(lab["toc"]), axis=-1) * lab["valid"][0, 0].numpy()
    tiles = [to_u8(hwc(img)), to_u8(prob), to_u8(hwc(out["toc"]) * fg),
             to_u8((hwc(torch.nn.functional.normalize(out["normal"], dim=1)) + 1) / 2 * fg),
             to_u8(np.clip(err / 0.1, 0, 1))]
    h = round(width * tiles[0].shape[0] / tiles[0].shape[1])
    return [np.asarray(Image.fromarray(t).resize((width, h))) for t in tiles]


ROW = "| {name} | {turns} | {mask_iou:.3f} | {iou_per_image_median:.3f} | {toc_err_median:.3f} | " \
      "{normal_err_median_deg:.1f} | {toc_within_1sigma:.2f} / {toc_within_2sigma:.2f} | {side_accuracy:.2f} | " \
      "{side_orientation_accuracy:.2f} | " \
      "{spread} | {paper_iou:.3f} | {seconds_per_image:.2f} |"


def main(argv: list[str] | None = None) -> None:
    with cli_errors():
        args = from_cli(PhotoBenchArgs, sys.argv[1:] if argv is None else argv, __doc__)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    folders = []
    for i, size in enumerate(args.sizes):
        folder = Path(args.data) / f"{size[0]}x{size[1]}"
        render(folder, tuple(size), args.n, args.seed + i, args.textures)
        folders.append(folder)
    lines = ["| set | checkpoint | turns | IoU (pooled) | IoU (median image) | TOC median | normal median (deg) | "
             "in 1 / 2 sigma | side right (head) | side right (TOC orientation) | quarter-turn IoU spread (median) | "
             "paper IoU (paper head) | s / image |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    sets = {"photo-like": folders}
    if args.sheet_n:
        sheet = Path(args.data) / f"sheet_{args.sizes[0][0]}x{args.sizes[0][1]}"
        render(sheet, tuple(args.sizes[0]), args.sheet_n, args.sheet_seed, args.textures, sheet=1.0)
        sets["on a sheet"] = [sheet]
    sets = {**sets, **{Path(f).name: [Path(f)] for f in args.upright if Path(f).is_dir()}}
    unknown = sorted(set(args.only) - set(sets))
    if unknown:
        raise ValueError(f"only={list(args.only)}: no set {unknown}; the sets are {sorted(sets)}")
    results = []
    for set_name, set_folders in sets.items():
        if args.only and set_name not in args.only:
            continue
        for ck in args.ckpts:
            for setting in args.turns:
                turns, mode = (str(setting).split() + ["fuse"])[:2]
                m, picture = score(ck, set_folders, int(turns), args.spread, args.grid_rows, mode)
                name = Path(ck).stem if Path(ck).stem != "last" else Path(ck).parent.name
                spread = f"{m['turn_spread_median']:.3f}" if "turn_spread_median" in m else "-"
                lines.append(f"| {set_name} " + ROW.format(name=name, spread=spread, **m))
                print(lines[-1], flush=True)
                results.append({"set": set_name, "ckpt": ck, **m})
                save_png(out / f"grid_{set_name}_{name}_t{turns}{mode}.png", picture)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps(results, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
