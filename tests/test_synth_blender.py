"""synth with Blender: labels vs the CPU reference, camera convention, rig, determinism.

Tiny images (64x48 .. 160x120, 1-4 spp) keep the whole file within about a minute.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

pytest.importorskip("bpy")

from foot.geometry.camera import Camera, intrinsics  # noqa: E402
from foot.io.exr import read_exr  # noqa: E402
from foot.geometry.raster import render_labels  # noqa: E402
from foot.standins.scans import pose_scan  # noqa: E402
from synth import blender as B  # noqa: E402
from synth.assets import load_scan  # noqa: E402
from synth.config import Appearance, CameraShell, RenderSettings, SynthConfig  # noqa: E402
from synth.labels import labels_from_channels  # noqa: E402
from synth.render import Renderer  # noqa: E402
from synth.shaders.toc import toc_emission_material  # noqa: E402
from synth.spec import sample_spec  # noqa: E402
from tests.helpers.toy import write_toy_scan  # noqa: E402

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    return load_scan(write_toy_scan(tmp_path_factory.mktemp("scans") / "toy_a"))


@pytest.fixture(scope="module")
def renderer():
    """Blender's own label pass: what the reference rasteriser is checked against."""
    with Renderer(labels="pass") as r:
        yield r


def _cfg(w, h, spp, **appearance):
    """Tiny renders; no clutter or leg (the reference rasteriser sees the foot only); cameras
    on the shell around the foot (no view of the floor beside it, none from standing height
    over a trouser that may hide it: these tests compare labels of a foot in view)."""
    return SynthConfig(camera=CameraShell(away_prob=0.0, standing_prob=0.0),
                       render=RenderSettings(width=w, height=h, spp=spp, threads=2, denoise=False),
                       appearance=Appearance(**{"n_distractors": (0, 0), "leg_prob": 0.0, **appearance}))


def compare_with_reference(maps, verts, faces, toc, cam):
    """(mask IoU, fraction of interior pixels with TOC error <= 0.002, median normal error deg)."""
    ref = render_labels(verts, faces, toc, cam)
    mb, mr = maps["mask"] > 0.5, ref["mask"] > 0.5
    iou = (mb & mr).sum() / max((mb | mr).sum(), 1)
    interior = binary_erosion(mb & mr, iterations=1)
    err = np.abs(maps["toc"] - ref["toc"]).max(-1)[interior]
    cosang = np.clip((maps["normal"] * ref["normal"]).sum(-1)[mb & mr], -1, 1)
    return iou, (err <= 0.002).mean(), np.median(np.degrees(np.arccos(cosang))), interior.sum()


@pytest.mark.parametrize("side", ["right", "left"])
def test_labels_agree_with_reference_rasteriser(scan, renderer, side):
    specs = (sample_spec(_cfg(160, 120, 4), [scan], [], [], seed=11, index=i) for i in range(50))
    spec = next(s for s in specs if s["foot"]["side"] == side)  # left = the mirrored scan
    maps = renderer.render(spec)
    verts, faces = renderer.foot_mesh(spec)
    cam = Camera.from_dict(spec["camera"])
    iou, toc_ok, normal_med, n = compare_with_reference(maps, verts, faces, scan.toc, cam)
    assert n > 200, "the foot must cover a good part of the image"
    assert iou >= 0.99
    assert toc_ok >= 0.99
    assert normal_med <= 1.0
    assert np.isfinite(maps["rgb"]).all() and 0.01 < maps["rgb"].mean() < 5.0


def test_raster_labels_equal_blenders_label_pass_with_leg_and_clutter(scan, renderer):
    """labels='raster' (the default) ray-casts what Blender's label pass renders, leg,
    trouser and clutter hiding the foot included, over the views of one scene."""
    cfg = _cfg(160, 120, 1, n_distractors=(2, 2), leg_prob=1.0, trouser_prob=1.0)
    V = cfg.camera.views_per_scene
    with Renderer() as fast:
        for i in range(2 * V, 3 * V):  # one scene, several cameras
            spec = sample_spec(cfg, [scan], [], [], seed=4, index=i)
            a, b = fast.render(spec), renderer.render(spec)
            ma, mb = a["mask"] > 0.5, b["mask"] > 0.5
            assert (ma | mb).sum() > 200
            assert (ma & mb).sum() / (ma | mb).sum() >= 0.99
            inner = binary_erosion(ma & mb, iterations=1)
            assert (np.abs(a["toc"] - b["toc"]).max(-1)[inner] <= 0.002).mean() >= 0.99
            cosang = np.clip((a["normal"] * b["normal"]).sum(-1)[ma & mb], -1, 1)
            assert np.median(np.degrees(np.arccos(cosang))) <= 1.0
            assert np.abs(a["depth"] - b["depth"])[inner].max() < 1e-4


def test_beauty_coverage_labels_are_unblended(scan):
    """labels='single': TOC = AOV / coverage from the filtered render; still foot-only values."""
    cfg = _cfg(160, 120, 4)
    cfg = SynthConfig(camera=CameraShell(framing=None), appearance=cfg.appearance, render=cfg.render)
    spec = sample_spec(cfg, [scan], [], [], seed=11, index=0)  # the foot as far as in the benchmark
    with Renderer(labels="single") as r:
        maps = r.render(spec)
        verts, faces = r.foot_mesh(spec)
    iou, toc_ok, normal_med, _ = compare_with_reference(maps, verts, faces, scan.toc,
                                                        Camera.from_dict(spec["camera"]))
    assert iou >= 0.99 and normal_med <= 2.0
    assert toc_ok >= 0.3  # a footprint average, not a pixel-centre value: see benchmarks/render.py
    assert maps["toc"].max() <= 1.0 + 1e-4  # no background blended in (no value > foot range)


@pytest.mark.parametrize("size,pp", [((64, 48), (0.0, 0.0)), ((48, 64), (5.3, -7.6)), ((80, 60), (-9.1, 4.4))])
def test_point_projects_where_blender_renders_it(size, pp, tmp_path):
    """A small sphere at X (~4 px radius) renders centred on Camera.project(X) (< 0.5 px),
    with the principal point off-centre and portrait/landscape frames."""
    import trimesh

    w, h = size
    B.reset()
    B.configure_render(w, h, 1, 0.0, False, 0, 0.01, 2, "cpu", 0)
    rng = np.random.default_rng(w)
    errors = []
    K = intrinsics(1.2 * w, w, h, cx=w / 2 + pp[0], cy=h / 2 + pp[1])
    cam = Camera.look_at([0.25, -0.2, 0.15], [0.0, 0.0, 0.02], K, w, h, roll=0.3)
    B.set_camera(cam.K, cam.R, cam.t, w, h)
    for k in range(3):
        X = np.array([0.0, 0.0, 0.02]) + rng.uniform(-0.03, 0.03, 3)
        radius = 4.0 * cam.world_to_camera(X[None])[0, 2] / K[0, 0]
        sphere = trimesh.creation.icosphere(subdivisions=4, radius=radius)
        ob = B.new_mesh_object(f"dot{k}", sphere.vertices + X, sphere.faces, toc=np.zeros((len(sphere.vertices), 3)))
        ob.data.materials.append(toc_emission_material())
        ob.pass_index = 1
        B.render_to_exr(str(tmp_path / "p.exr"))
        m = labels_from_channels(read_exr(tmp_path / "p.exr"), cam.R)["mask"]
        B.require_bpy().data.objects.remove(ob, do_unlink=True)
        ii, jj = np.nonzero(m > 0.5)
        assert len(ii) >= 4, "the dot must cover a few pixels"
        centroid = np.array([jj.mean() + 0.5, ii.mean() + 0.5])
        uv, _ = cam.project(X[None])
        errors.append(np.linalg.norm(centroid - uv[0]))
    assert max(errors) < 0.5, errors


def test_rig_matches_numpy_skinning_and_carries_toc(scan, renderer):
    spec = sample_spec(_cfg(96, 72, 2), [scan], [], [], seed=5, index=3)
    spec["foot"]["z_p"] = [0.3, -0.2, 0.15, 0.5, 0.2]  # all 5 DoF at once
    ob = renderer.prepare(spec)
    blender = B.evaluated_vertices(ob)
    ref = pose_scan(scan.verts, scan.baked(), spec["foot"]["z_p"])
    assert np.abs(blender - ref).max() < 1e-5
    assert np.linalg.norm(ref - scan.verts, axis=1).max() > 0.01  # the pose really moved it
    maps = renderer.render_view(spec["camera"], spec)
    verts, faces = renderer.foot_mesh(spec)
    iou, toc_ok, _, _ = compare_with_reference(maps, verts, faces, scan.toc, Camera.from_dict(spec["camera"]))
    assert iou >= 0.99 and toc_ok >= 0.99  # rest-pose TOC seen on the posed geometry


def test_same_spec_same_labels(scan):
    spec = sample_spec(_cfg(64, 48, 2), [scan], [], [], seed=2, index=9)
    outs = []
    for _ in range(2):
        with Renderer() as r:
            outs.append(r.render(json.loads(json.dumps(spec))))
    for k in ("mask", "toc", "normal", "depth"):
        np.testing.assert_array_equal(outs[0][k], outs[1][k])
    np.testing.assert_allclose(outs[0]["rgb"], outs[1]["rgb"], atol=1e-3)


def test_hdri_and_texture_folders_are_used(scan, tmp_path):
    from PIL import Image

    from foot.io.exr import write_exr
    from synth.assets import hdri_files, texture_files

    (tmp_path / "hdri").mkdir()
    (tmp_path / "tex").mkdir()
    h, w = 16, 32
    sky = np.linspace(0.2, 3.0, h, dtype=np.float32)[:, None] * np.ones((h, w), np.float32)
    write_exr(tmp_path / "hdri" / "grad.exr", {"R": sky, "G": sky * 0.9, "B": sky * 1.1})
    Image.fromarray((np.indices((32, 32)).sum(0) % 2 * 200 + 30).astype(np.uint8)).convert("RGB").save(
        tmp_path / "tex" / "check.png")
    hdris, textures = hdri_files(tmp_path / "hdri"), texture_files(tmp_path / "tex")
    spec = sample_spec(_cfg(64, 48, 2, photo_floor_prob=1.0), [scan], hdris, textures, seed=1, index=0)
    assert spec["world"]["kind"] == "hdri" and spec["world"]["path"].endswith("grad.exr")
    assert spec["floor"]["kind"] == "image" and spec["floor"]["path"].endswith("check.png")
    with Renderer() as r:
        maps = r.render(spec)
    assert np.isfinite(maps["rgb"]).all() and maps["rgb"].mean() > 0.01
    assert maps["mask"].sum() > 20


def test_gpu_request_without_gpu_is_a_clear_error():
    B.reset()
    if B.select_device("auto") != "CPU":
        pytest.skip("a GPU is present")
    with pytest.raises(RuntimeError, match="device=gpu but Cycles found no"):
        B.select_device("gpu")


def test_distractors_occlude_without_corrupting_labels(scan, renderer):
    spec = sample_spec(_cfg(96, 72, 1), [scan], [], [], seed=3, index=0)
    cam = Camera.from_dict(spec["camera"])
    lo, hi = np.asarray(spec["foot"]["bbox"])
    between = 0.6 * cam.center + 0.4 * (lo + hi) / 2  # on the line of sight to the foot
    spec["distractors"] = [{"shape": "ball", "location": between.tolist(), "size": [0.012] * 3,
                            "yaw_deg": 0.0, "color": [0.8, 0.1, 0.1], "roughness": 0.5}]
    maps = renderer.render(spec)
    verts, faces = renderer.foot_mesh(spec)
    ref = render_labels(verts, faces, scan.toc, cam)
    mb, mr = maps["mask"] > 0.5, ref["mask"] > 0.5
    assert not (mb & ~mr).any()  # clutter only removes foot pixels
    assert (mr & ~mb).sum() > 10  # and it does hide some
    inner = binary_erosion(mb, iterations=1)
    assert np.abs(maps["toc"] - ref["toc"]).max(-1)[inner].max() <= 0.002


def test_every_procedural_floor_kind_builds_and_renders(tmp_path):
    from synth.shaders.floor import FLOOR_KINDS, floor_material

    assert len(FLOOR_KINDS) >= 20
    B.reset()
    B.configure_render(24, 16, 1, 0.0, False, 1, 1.5, 2, "cpu", 0)
    plane = B.new_mesh_object("floor", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float),
                              np.array([[0, 1, 2], [0, 2, 3]]))
    light = B.require_bpy().data.objects.new("sun", B.require_bpy().data.lights.new("sun", "SUN"))
    B.scene().collection.objects.link(light)
    cam = Camera.look_at([0.0, -0.3, 0.4], [0, 0, 0], intrinsics(30, 24, 16), 24, 16)
    B.set_camera(cam.K, cam.R, cam.t, 24, 16)
    means = []
    params = {"scale": 3.0, "rotation_deg": 10.0, "c1": [0.1, 0.2, 0.6], "c2": [0.9, 0.8, 0.2],
              "c3": [0.5, 0.1, 0.1], "roughness": 0.5, "bump": 0.2, "aux": 0.3}
    for kind in FLOOR_KINDS:
        plane.data.materials.clear()
        plane.data.materials.append(floor_material({"kind": kind, "params": params}))
        B.render_to_exr(str(tmp_path / "f.exr"))
        rgb = np.stack([read_exr(tmp_path / "f.exr")[f"ViewLayer.Combined.{c}"] for c in "RGB"], -1)
        assert np.isfinite(rgb).all() and rgb.mean() > 0, kind
        means.append(rgb.mean(axis=(0, 1)))
    # the kinds really differ (not one fallback pattern)
    assert len({tuple(np.round(m, 3)) for m in means}) >= 15


def test_the_leg_wears_the_foots_own_skin(scan):
    """With the scan's UVs in the spec the leg takes the foot's material and a UV layer of its
    strips (no seam of colour at the cut); without them, the plain skin tone of before."""
    import bpy

    cfg = _cfg(64, 48, 1, leg_prob=1.0, trouser_prob=0.0)
    spec = sample_spec(cfg, [scan], [], [], seed=3, index=0)
    assert spec["foot"]["leg"]["uv"] is not None
    with Renderer() as r:
        r.prepare(spec)
        leg = next(o for o in bpy.data.objects if o.name.startswith("leg"))
        foot = next(o for o in bpy.data.objects if o.name == f"scan_{scan.id}")
        assert leg.active_material == foot.active_material and len(leg.data.uv_layers) == 1
        plain = json.loads(json.dumps(spec))
        plain["foot"]["leg"]["uv"] = None
        r.prepare(plain)
        leg = next(o for o in bpy.data.objects if o.name.startswith("leg"))
        assert leg.active_material.name.startswith("leg") and len(leg.data.uv_layers) == 0
