"""pipeline.photos end to end on a Blender scene (slow tier): the real predictor, poses from an
A4 sheet, the reconstruction and the measurements; photos turned a quarter turn (content turned,
no EXIF tag) among upright ones give the same foot."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

pytestmark = [pytest.mark.slow, pytest.mark.blender]

ROOT = Path(__file__).resolve().parents[1]
TURNED = ("0001", "0004", "0006", "0009")  # a quarter turn one way or the other


def python_m(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


@pytest.fixture(scope="module")
def a4_scene(cache_dir) -> Path:
    """12 views of held-out scan_07 on an A4 sheet (the README's A4 scene, seed 0; rendered once
    into the test cache)."""
    scene = cache_dir / "photos_e2e_a4_scene"
    python_m("synth.scene", f"out={scene}", "views=12", "width=480", "height=640", "spp=4", "scan=scan_07",
             "seed=0", "sheet=a4")  # kept as is when already rendered with this config
    return scene


def photos(scene: Path, folder: Path, turned: dict[str, Image.Transpose]) -> Path:
    folder.mkdir(parents=True)
    for png in sorted((scene / "rgb").glob("*.png")):
        im = Image.open(png).convert("RGB")
        im = im.transpose(turned[png.stem]) if png.stem in turned else im
        im.save(folder / f"{png.stem}.jpg", quality=92)
    return folder


def test_quarter_turned_photos_give_the_same_length(a4_scene, tmp_path):
    turns = {name: (Image.Transpose.ROTATE_90, Image.Transpose.ROTATE_270)[i % 2] for i, name in enumerate(TURNED)}
    lengths = {}
    for kind, turned in (("uniform", {}), ("mixed", turns)):
        out = tmp_path / kind
        python_m("pipeline.photos", f"images={photos(a4_scene, tmp_path / f'{kind}_jpg', turned)}", f"out={out}",
                 "board=a4")
        summary = json.loads((out / "photos.json").read_text())
        # the shipped photo_v15 poses 9 of the 12 (photo_v7 10): three from behind or with
        # three sides the foot cue cannot turn are left out; before the sheet finder preferred
        # the whole sheet to the piece beside the foot its paper head outlines, 6 (README)
        assert summary["side"] == "right" and len(summary["registered"]) >= 8, summary
        lengths[kind] = summary["length_mm"]
    # what this guards against gave 242 against 268 mm (10 %); two runs of the same photos
    # that differ only in the pose step's random draws now scatter by several mm (README,
    # photos_unseen s7008: +10.0 and +1.8 mm with the same cameras), so 3 % (about 8 mm)
    assert abs(lengths["mixed"] / lengths["uniform"] - 1) < 0.03, lengths
