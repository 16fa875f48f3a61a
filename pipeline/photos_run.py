"""The work of ``python -m pipeline.photos`` (:mod:`pipeline.photos`: its keys and ``--help``):
the photos, upright, then each step as the command a user would type, in a staging folder
swapped in whole (the module doc of :mod:`pipeline.photos` lists the steps and files)."""
from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import asdict
from pathlib import Path

from PIL import Image

from foot.children import stop_on_signals
from foot.io.atomic import check_writable, write_json_atomic
from foot.io.photo import read_photo, to_uint8
from pipeline.orientation import foot_axes, match_frames
from pipeline.photos_config import PhotosConfig
from pipeline.photos_out import check_out, failed_path, staging, swap_in
from pipeline.photos_page import export_mesh, page, write_measurements
from pipeline.runcmd import CommandError, run_command, stage_env

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png")


def list_photos(folder: Path, min_photos: int) -> list[Path]:
    """The photos (.jpg/.jpeg/.png, not hidden) of ``folder``, sorted; FileNotFoundError for a
    missing folder, ValueError for fewer than ``min_photos``."""
    if not folder.is_dir():
        raise FileNotFoundError(f"photo folder not found: {folder}")
    photos = sorted(p for p in folder.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES and not p.name.startswith("."))
    if len(photos) < min_photos:
        raise ValueError(f"{folder}: {len(photos)} photos (.jpg/.png); need at least {min_photos} "
                         "taken around the foot")
    return photos


def upright_copy(src: Path, dst: Path, long_side: int) -> tuple[int, int]:
    """``src`` read by :func:`foot.io.photo.read_photo` (upright, 8/16-bit, grey, palette, alpha,
    CMYK; anything else refused naming the file) and resized to ``long_side`` as an 8-bit RGB
    PNG at ``dst``; its (width, height) in pixels."""
    im = Image.fromarray(to_uint8(read_photo(src)))
    s = long_side / max(im.size)
    im = im.resize((max(1, round(im.width * s)), max(1, round(im.height * s))), Image.Resampling.LANCZOS)
    dst.parent.mkdir(parents=True, exist_ok=True)
    im.save(dst)
    return im.size


def run_photos(cfg: PhotosConfig, log=print, python: str = sys.executable) -> dict:
    """Every step of the module doc, built in a staging folder beside ``out=`` and swapped in
    whole when it ends well (:mod:`pipeline.photos_out`); returns the summary (also
    ``OUT/photos.json``). Bad inputs raise FileNotFoundError / ValueError (OSError for an
    unwritable ``out``) before any step; a failed step raises RuntimeError with the step's own
    error line."""
    src, out = Path(cfg.images), Path(cfg.out)
    photos = list_photos(src, cfg.min_photos)
    check_out(out, src)
    check_writable(out.resolve().parent)
    with stop_on_signals(), staging(out) as stage:
        try:
            summary = build(cfg, photos, stage, log, python)
        except StepFailed as e:
            raise RuntimeError(e.line(failed_path(out) / "logs")) from None
        summary["page"] = str(out / "index.html")
        write_json_atomic(stage / "photos.json", summary)
        swap_in(stage, out)
    return summary


#: the command each step runs (``python -m MODULE [ARGS]``; tests swap in stand-ins)
STEPS = {"predict": ("train.predict",), "poses": ("reconstruct.poses",), "reconstruct": ("reconstruct",),
         "measure": ("reconstruct.measure_fuse",)}


class StepFailed(Exception):
    """A step's command failed: its name, its own error line and what it was doing."""

    def __init__(self, name: str, reason: str, what: str = ""):
        super().__init__(f"{name}: {reason}")
        self.name, self.reason, self.what = name, reason, what

    def line(self, logs: Path) -> str:
        """One line: what failed, the step's own error (no second 'error:'), its log."""
        head = self.what or f"{self.name} failed"
        return f"{head}: {self.reason} (log: {logs / f'{self.name}.log'})"


def take_photos(photos: list[Path], rgb: Path, long_side: int) -> list[str]:
    """Upright copies of ``photos`` as ``rgb/STEM.png``; the stems (two photos with one stem
    are refused by name: ValueError)."""
    seen: dict[str, Path] = {}
    for p in photos:
        if p.stem in seen:
            raise ValueError(f"photos {seen[p.stem].name} and {p.name} have the same name: rename one")
        seen[p.stem] = p
    for p in photos:
        upright_copy(p, rgb / f"{p.stem}.png", long_side)
    return list(seen)


def build(cfg: PhotosConfig, photos: list[Path], out: Path, log, python: str) -> dict:
    """Run every step into the (staging) folder ``out`` (the files of the module doc); the
    summary (``photos.json``'s content but ``page``). StepFailed for a failed step."""
    t0, env, logs = time.perf_counter(), stage_env(cfg.threads), out / "logs"
    names = take_photos(photos, out / "rgb", cfg.long_side)
    warnings = match_frames(out / "rgb", names)
    for w in warnings:
        log(f"warning: {w}")

    def step(name: str, *args: str, what: str = "") -> None:
        log(f"{name} ...")
        try:
            run_command([python, "-m", *STEPS[name], *args], logs / f"{name}.log", log, 30.0, env)
        except CommandError as e:
            raise StepFailed(name, e.reason, what) from None

    step("predict", f"scene={out}", *([f"ckpt={cfg.ckpt}"] if cfg.ckpt else []))
    step("poses", f"scene={out}", "inputs=pred", *([f"board={cfg.board}"] if cfg.board else []),
         what="the photos' camera poses could not be recovered")
    axes = foot_axes(out / "pred", names)
    left_out = json.loads((out / "poses.json").read_text())["unregistered"]
    for name in left_out:  # photos without a camera take no part in the reconstruction
        (out / "unregistered").mkdir(exist_ok=True)
        shutil.move(str(out / "pred" / f"{name}.exr"), str(out / "unregistered" / f"{name}.exr"))
    if left_out:
        log(f"warning: {len(left_out)} photos did not register and are left out: {left_out}")
    step("reconstruct", f"scene={out}", "method=all", "inputs=pred")
    mesh = out / "recon" / cfg.method / "mesh.ply"
    posed = len(names) - len(left_out)
    step("measure", f"recon={out / 'recon'}", f"out={out / 'measure'}",
         what=f"the foot could not be measured on the meshes from the {posed} of {len(names)} photos posed"
              + (" (more photos that show the whole sheet would pose more)" if left_out else ""))
    export_mesh(mesh, out)
    measurements = write_measurements(out / "measure" / "measurements.json", out)
    report = json.loads((out / "poses.json").read_text())
    page(out, names, report, measurements, cfg.method, warnings)
    return {"config": asdict(cfg), "photos": names, "registered": report["registered"],
            "side": report["side"], "side_source": report.get("side_source"), "p_left": report.get("p_left"),
            "p_left_orientation": report.get("p_left_orientation"),
            "seconds": time.perf_counter() - t0, "length_mm": measurements["length_mm"],
            "sizes": measurements["sizes"], "warnings": warnings, "foot_axis_deg": axes}
