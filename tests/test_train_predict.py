"""predict: EXR round trip at any image size, scene layout, and clear errors on bad input."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image

from foot.io.exr import read_exr, read_maps
from train.checkpoint import load_checkpoint, model_from_checkpoint, save_checkpoint
from train.config import PredictConfig
from train.inference import PredictError, run_predict

CHANNELS = {"mask", "toc.x", "toc.y", "toc.z", "toc_std.x", "toc_std.y", "toc_std.z",
            "normal.x", "normal.y", "normal.z", "normal_unc", "left", "paper"}  # left, paper: optional heads


def _images(folder, rng):
    folder.mkdir(parents=True)
    u8 = lambda h, w, c: rng.integers(0, 256, (h, w, c), dtype=np.uint8)  # noqa: E731
    Image.fromarray(u8(64, 48, 3)).save(folder / "same.png")
    Image.fromarray(u8(70, 50, 3)).save(folder / "odd.png")
    Image.fromarray(u8(41, 90, 3)).save(folder / "wide.jpg", quality=90)
    Image.fromarray(u8(33, 41, 1)[..., 0]).save(folder / "grey.png")
    Image.fromarray(u8(64, 48, 4)).save(folder / "alpha.png")


def test_round_trip_writes_valid_float_exrs(ckpt, tmp_path):
    _images(tmp_path / "img", np.random.default_rng(0))
    out = tmp_path / "out"
    # refine=False, turns=1: the first pass alone, so the training-size image must equal the network
    summary = run_predict(PredictConfig(ckpt=ckpt, images=str(tmp_path / "img"), out=str(out),
                                        batch_size=2, device="cpu", refine=False, turns=1))
    assert summary["n_images"] == 5 and (out / "predict.json").is_file()
    assert summary["refine"] is False
    for p in sorted((tmp_path / "img").iterdir()):
        w, h = Image.open(p).size
        raw = read_exr(out / f"{p.stem}.exr")
        assert set(raw) == CHANNELS
        assert all(raw[c].dtype == np.float32 for c in CHANNELS - {"mask", "left", "paper"})
        assert 0.0 <= summary["left_prob"][p.stem] <= 1.0  # pooled footedness per image
        m = read_maps(out / f"{p.stem}.exr")
        assert m["toc"].shape == (h, w, 3) and m["mask"].shape == (h, w)
        assert m["mask"].min() >= 0 and m["mask"].max() <= 1
        fg = m["mask"] >= 0.5
        assert (m["toc"][~fg] == 0).all() and (m["toc"] >= 0).all() and (m["toc"] <= 1).all()
        np.testing.assert_allclose(np.linalg.norm(m["normal"][fg], axis=-1), 1, atol=1e-4)
        assert (m["toc_std"] > 0).all() and (m["normal_unc"] > 0).all() and (m["normal_unc"] < 180).all()
        assert (out / "previews" / f"{p.stem}.png").is_file()
    # an image of the training size goes through unchanged: same numbers as the network's
    ck = load_checkpoint(ckpt)
    net = model_from_checkpoint(ck)
    img = np.asarray(Image.open(tmp_path / "img" / "same.png"), dtype=np.float32) / 255
    with torch.no_grad():
        direct = net(torch.from_numpy(img).permute(2, 0, 1)[None])
    m = read_maps(out / "same.exr")
    prob = torch.sigmoid(direct["mask_logit"])[0, 0].numpy()
    np.testing.assert_allclose(m["mask"], prob, atol=2e-3)  # half-precision channel
    std = torch.exp(0.5 * direct["toc_logvar"])[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(m["toc_std"], std, rtol=1e-4)


def test_scene_layout_via_the_cli(ckpt, tmp_path):
    scene = tmp_path / "scene"
    _images(scene / "rgb", np.random.default_rng(1))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "train.predict", f"ckpt={ckpt}", f"scene={scene}",
                        "device=cpu"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    names = sorted(p.name for p in (scene / "pred").glob("*.exr"))
    assert names == ["alpha.exr", "grey.exr", "odd.exr", "same.exr", "wide.exr"]
    summary = json.loads((scene / "pred" / "predict.json").read_text())
    assert summary["ckpt_step"] == 2
    assert summary["refine"] is True  # trained with the default foot crops: second pass on
    assert not (tmp_path / "outputs").exists()  # hydra leaves no run folders behind
    bad = subprocess.run([sys.executable, "-m", "train.predict", f"ckpt={scene / 'rgb' / 'odd.png'}",
                          f"scene={scene}"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert bad.returncode == 2 and "odd.png" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_bad_inputs_name_the_file(ckpt, tmp_path):
    _images(tmp_path / "img", np.random.default_rng(2))
    (tmp_path / "img" / "broken.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(PredictError, match="broken.png"):
        run_predict(PredictConfig(ckpt=ckpt, images=str(tmp_path / "img"), out=str(tmp_path / "o")))
    assert not (tmp_path / "o").exists() or not list((tmp_path / "o").glob("*.exr"))
    with pytest.raises(PredictError, match="empty"):
        (tmp_path / "empty").mkdir()
        run_predict(PredictConfig(ckpt=ckpt, images=str(tmp_path / "empty"), out=str(tmp_path / "o")))
    with pytest.raises(PredictError, match="nope.ckpt"):
        run_predict(PredictConfig(ckpt=str(tmp_path / "nope.ckpt"), images=str(tmp_path / "img"),
                                  out=str(tmp_path / "o")))
    ck = load_checkpoint(ckpt)
    ck["model_config"]["widths"] = [8, 16, 64]
    save_checkpoint(tmp_path / "other.ckpt", ck)
    (tmp_path / "img" / "broken.png").unlink()
    with pytest.raises(ValueError, match="other.ckpt"):
        run_predict(PredictConfig(ckpt=str(tmp_path / "other.ckpt"), images=str(tmp_path / "img"),
                                  out=str(tmp_path / "o")))
    with pytest.raises(PredictError, match="exactly one"):
        run_predict(PredictConfig(ckpt=ckpt))
    with pytest.raises(PredictError, match="clip.mp4"):
        run_predict(PredictConfig(ckpt=ckpt, video=str(tmp_path / "clip.mp4"), out=str(tmp_path / "v")))


def test_exif_orientation_is_applied(ckpt, tmp_path):
    """A phone JPEG stored landscape with EXIF 'rotate 90' is predicted upright (portrait)."""
    folder = tmp_path / "phone"
    folder.mkdir()
    u8 = np.random.default_rng(5).integers(0, 256, (48, 80, 3), dtype=np.uint8)
    exif = Image.Exif()
    exif[0x0112] = 6  # Orientation: rotate 90 CW to display
    Image.fromarray(u8).save(folder / "IMG_0001.JPG", quality=92, exif=exif)
    run_predict(PredictConfig(ckpt=ckpt, images=str(folder), out=str(tmp_path / "out"), device="cpu"))
    m = read_maps(tmp_path / "out" / "IMG_0001.exr")
    assert m["mask"].shape == (80, 48)  # upright: height 80, width 48


def test_exported_checkpoint_is_small_and_predicts_the_same(ckpt, tmp_path):
    from train.checkpoint import checkpoint_path, export_checkpoint

    dst = tmp_path / "shipped.ckpt"
    facts = export_checkpoint(ckpt, dst, {"command": "python -m train ..."})
    assert facts["command"] == "python -m train ..." and "optimizer" not in facts
    small, full = load_checkpoint(dst), load_checkpoint(ckpt)
    assert "optimizer" not in small and all(v.dtype != torch.float32 for v in small["model"].values())
    assert os.path.getsize(dst) < 0.7 * os.path.getsize(ckpt)
    x = torch.rand(1, 3, 64, 48)
    a, b = model_from_checkpoint(small)(x), model_from_checkpoint(full)(x)
    assert torch.allclose(a["toc"], b["toc"], atol=2e-2)
    assert checkpoint_path(str(dst)) == dst


def test_distorted_colmap_scene_is_predicted_on_its_undistorted_images(ckpt, tmp_path):
    from foot.scene import colmap
    from foot.geometry.camera import Camera, intrinsics
    from foot.geometry.distortion import Distortion, undistort

    cam = Camera.look_at([0.3, 0.0, 0.2], [0, 0, 0], intrinsics(60.0, 48, 64), 48, 64, name="v0")
    lens = Distortion(k1=-0.2, k2=0.05)
    colmap.write_model_text(tmp_path / "s" / "sparse", [cam], distortions={"v0": lens})
    (tmp_path / "s" / "images").mkdir()
    raw = np.random.default_rng(1).integers(0, 256, (64, 48, 3), dtype=np.uint8)
    Image.fromarray(raw).save(tmp_path / "s" / "images" / "v0.png")
    run_predict(PredictConfig(ckpt=ckpt, scene=str(tmp_path / "s"), device="cpu", refine=False))
    got = read_maps(tmp_path / "s" / "pred" / "v0.exr")
    Image.fromarray(undistort(raw, cam, lens)).save(tmp_path / "u.png")
    (tmp_path / "u").mkdir()
    (tmp_path / "u.png").rename(tmp_path / "u" / "v0.png")
    run_predict(PredictConfig(ckpt=ckpt, images=str(tmp_path / "u"), out=str(tmp_path / "uo"), device="cpu",
                              refine=False))
    want = read_maps(tmp_path / "uo" / "v0.exr")
    np.testing.assert_allclose(got["toc_std"], want["toc_std"], rtol=1e-5)
