"""``python -m pipeline.photos images=DIR out=DIR``: phone photos of a foot -> a measured mesh.

Each step is the command a user would type (``sys.executable -m ...``, logs in ``OUT/logs/``):

1. the photos, upright (EXIF orientation), 8-bit RGB, resized to ``long_side``, as ``OUT/rgb/NAME.png``
2. ``python -m train.predict scene=OUT`` (the shipped checkpoint unless ``ckpt=``)
3. ``python -m reconstruct.poses scene=OUT``: cameras from the TOC matches (``OUT/cameras.json``,
   ``OUT/sparse/0`` COLMAP text model, ``OUT/poses.json``); the predictions of photos that do
   not register move to ``OUT/unregistered/``
4. ``python -m reconstruct scene=OUT method=METHOD inputs=pred``: FOCUS-SfM, FOCUS-O, hybrid
5. ``python -m reconstruct.measure_fuse``: measurements of every mesh, each taken from the
   method the measurement benchmark shows best, with error bars
6. ``OUT/foot.ply``, ``OUT/foot.stl`` (for orthotics labs), ``OUT/measurements.json`` and
   ``.csv`` with EU / UK / US / Mondopoint sizes, and ``OUT/index.html`` (photos, predictions,
   mesh views, measurements).

With ``board=aruco_a3`` (the foot standing on the printed marker frame) or ``board=a4`` /
``board=letter`` (a plain sheet of paper) the cameras, the scale and the floor come from the
board's markers or the sheet's sides, so even coarse predictions give metric poses;
without a reference in view the cameras come from TOC matches and the metric scale is the
mean FIND foot's (``OUT/poses.json`` says so and by how much it may be off).

The command owns ``out=`` (:mod:`pipeline.photos_out`): every step writes into a staging
folder beside it (``OUT`` above), swapped in whole when the run ends well, so a rerun never
mixes runs and a failed, stopped or killed run leaves the previous result. Its steps die with
it (:mod:`foot.children`); a failed step is reported by its own one-line error. Photos are
read by :func:`foot.io.photo.read_photo`; photos framed against the others (landscape among
portrait) are named in a warning (:mod:`pipeline.orientation`).
"""
from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

from PIL import Image

from foot.board import REFERENCES
from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.atomic import check_writable, write_json_atomic
from foot.io.photo import read_photo, to_uint8
from foot.children import stop_on_signals
from pipeline.orientation import foot_axes, match_frames
from pipeline.photos_out import check_out, failed_path, staging, swap_in
from pipeline.photos_page import export_mesh, page, write_measurements
from pipeline.runcmd import CommandError, run_command, stage_env

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass(frozen=True)
class PhotosConfig:
    """images: folder of photos (JPEG or PNG, any size); out: output folder; ckpt: predictor
    checkpoint (None: the shipped one); method: which reconstruction becomes ``foot.ply``
    (sfm, o or sfm+o; all three are run); long_side: photos are resized to this (pixels);
    min_photos: fewer is an error; threads: threads of every step; board: what the foot stands
    on (``foot.board.REFERENCES``): the printed ArUco frame aruco_a3 (print
    ``docs/board_aruco_a3.png`` at 100 %) or a plain sheet of paper (a4, letter), which gives
    the cameras, the metric scale and the floor; None = cameras from TOC matches and scale
    from the mean FIND foot."""
    images: Optional[str] = None
    out: Optional[str] = None
    ckpt: Optional[str] = None
    method: str = "sfm+o"
    long_side: int = 640
    min_photos: int = 3
    threads: int = 2
    board: Optional[str] = None

    def validate(self) -> None:
        """Raise ValueError for missing images/out, an unknown method or board, long_side < 64."""
        if not self.images or not self.out:
            raise ValueError("images=DIR and out=DIR are required (python -m pipeline.photos --help)")
        if self.method not in ("sfm", "o", "sfm+o"):
            raise ValueError(f"method must be sfm, o or sfm+o, got {self.method!r}")
        if self.long_side < 64:
            raise ValueError(f"long_side must be >= 64, got {self.long_side}")
        if self.board is not None and self.board not in REFERENCES:
            raise ValueError(f"board must be one of {sorted(REFERENCES)} or null, got {self.board!r}")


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
    step("measure", f"recon={out / 'recon'}", f"out={out / 'measure'}")
    export_mesh(mesh, out)
    measurements = write_measurements(out / "measure" / "measurements.json", out)
    report = json.loads((out / "poses.json").read_text())
    page(out, names, report, measurements, cfg.method, warnings)
    return {"config": asdict(cfg), "photos": names, "registered": report["registered"],
            "side": report["side"], "side_source": report.get("side_source"), "p_left": report.get("p_left"),
            "p_left_orientation": report.get("p_left_orientation"),
            "seconds": time.perf_counter() - t0, "length_mm": measurements["length_mm"],
            "sizes": measurements["sizes"], "warnings": warnings, "foot_axis_deg": axes}


USAGE = __doc__.split("\n\n")[0] + """

usage: python -m pipeline.photos images=DIR out=DIR [ckpt=PATH] [method=sfm+o] [long_side=640]
       [board=aruco_a3|a4|letter]"""


def main(argv=None) -> int:
    """``python -m pipeline.photos KEY=VALUE ...``: exit status 0, 2 on a failed step or bad
    input (one ``error:`` line), 130 on Ctrl-C."""
    with cli_errors(RuntimeError):
        cfg = from_cli(PhotosConfig, list(sys.argv[1:] if argv is None else argv), USAGE)
        s = run_photos(cfg)
    print(f"done in {s['seconds']:.0f} s: foot length {s['length_mm']:.1f} mm, sizes {s['sizes']}; open {s['page']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
