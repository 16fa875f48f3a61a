"""Lens distortion: COLMAP's formulas, their inverse, undistortion at the Scene boundary, and
a distorted COLMAP scene that reconstructs like its pinhole twin."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from foot.scene import colmap
from foot.geometry.camera import Camera, intrinsics
from foot.geometry.distortion import Distortion, distort, distorted_pixels, pinhole_pixels, undistort
from foot.scene.folder import Scene

PHONE = Distortion(k1=-0.12, k2=0.05, p1=8e-4, p2=-5e-4)


def _cam(w=96, h=128):
    return Camera.look_at([0.3, -0.2, 0.25], [0.1, 0.0, 0.03], intrinsics(110.0, w, h, cx=49.0, cy=62.5), w, h,
                          name="0000")


def test_formula_is_colmaps_and_inverts():
    x, y = 0.3, -0.2
    r2 = x * x + y * y
    rad = 1 + PHONE.k1 * r2 + PHONE.k2 * r2 * r2
    want = [x * rad + 2 * PHONE.p1 * x * y + PHONE.p2 * (r2 + 2 * x * x),
            y * rad + PHONE.p1 * (r2 + 2 * y * y) + 2 * PHONE.p2 * x * y]
    np.testing.assert_allclose(PHONE.apply(np.array([[x, y]]))[0], want, rtol=1e-14)
    cam = _cam()
    uv = cam.pixel_centers()
    back = pinhole_pixels(cam, PHONE, distorted_pixels(cam, PHONE, uv))
    assert np.abs(back - uv).max() < 1e-9
    assert np.abs(distorted_pixels(cam, PHONE, uv) - uv).max() > 2.0  # it really moves pixels


def test_undistort_inverts_distort_on_a_smooth_image():
    cam = _cam()
    jj, ii = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    img = np.stack([np.sin(jj / 9.0), np.cos(ii / 11.0), np.sin((ii + jj) / 13.0)], -1).astype(np.float32)
    back = undistort(distort(img, cam, PHONE), cam, PHONE)
    inner = (slice(12, -12), slice(12, -12))
    assert np.abs(back[inner] - img[inner]).max() < 0.02
    labels = (jj // 7 % 3).astype(np.float32)
    exact = undistort(distort(labels, cam, PHONE, nearest=True), cam, PHONE, nearest=True)
    assert np.isin(exact, [0, 1, 2]).all() and (exact[inner] == labels[inner]).mean() > 0.97


@pytest.mark.parametrize("model_dist", [Distortion(k1=-0.08), Distortion(k1=-0.1, k2=0.04), PHONE])
def test_colmap_models_keep_their_distortion(tmp_path, model_dist):
    cam = _cam()
    colmap.write_model_text(tmp_path, [cam], distortions={cam.name: model_dist})
    text = (tmp_path / "cameras.txt").read_text()
    want = "SIMPLE_RADIAL" if model_dist.k2 == 0 else "RADIAL" if model_dist.p1 == 0 else "OPENCV"
    assert want in text
    cams, dists = colmap.read_model_with_distortion(tmp_path)
    np.testing.assert_allclose(cams[0].K, cam.K)
    assert dists[cam.name] == model_dist


def test_distorted_colmap_scene_reconstructs_like_its_pinhole_twin(tmp_path):
    """A foot-sized ellipsoid seen by 6 pinhole cameras, then the same captures as an OPENCV
    lens would record them (images and oracle labels distorted) in a COLMAP model: the
    Scene undistorts them and FOCUS-SfM's points land as close to the surface."""
    from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
    from reconstruct.run import reconstruct_scene
    from tests.helpers.synthetic import ellipsoid, ring_cameras, write_scene

    v, f, toc = ellipsoid(subdivisions=5)
    cams = ring_cameras(6, f=300.0, width=240, height=320)
    pin = write_scene(tmp_path / "pinhole", v, f, toc, cams)
    lens = tmp_path / "lens"
    (lens / "images").mkdir(parents=True)
    colmap.write_model_text(lens / "sparse" / "0", cams, distortions={c.name: PHONE for c in cams})
    scene = Scene(pin)
    for c in cams:
        grey = np.full((c.height, c.width, 3), 128, np.uint8)
        Image.fromarray(distort(grey, c, PHONE)).save(lens / "images" / f"{c.name}.png")
        maps = {k: distort(m, c, PHONE, nearest=True) for k, m in scene.oracle(c.name).items()}
        Scene(lens).write_maps("oracle", c.name, maps, float_normals=True)
    (lens / "mesh.obj").write_bytes((pin / "mesh.obj").read_bytes())
    got = Scene(lens)
    assert not got.distortion(cams[0].name).is_identity
    m0 = scene.oracle(cams[0].name)["mask"] > 0.5
    m1 = got.oracle(cams[0].name)["mask"] > 0.5
    assert (m0 & m1).sum() / (m0 | m1).sum() > 0.98  # undistorted back onto the pinhole camera
    cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=6))
    scores = {}
    for name, folder in (("pinhole", pin), ("lens", lens)):
        reconstruct_scene(folder, "sfm", "oracle", 0, cfg)
        scores[name] = json.loads((folder / "recon" / "sfm" / "metrics.json").read_text())
    a = scores["pinhole"]["mesh"]["chamfer_mm"]["mean"]
    b = scores["lens"]["mesh"]["chamfer_mm"]["mean"]
    assert b <= 1.10 * a + 0.05, (a, b)  # within 10 % of the scene rendered without distortion
    assert scores["lens"]["points"]["distance_mm"]["mean"] < 0.2
