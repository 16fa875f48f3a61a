"""Apply a job spec (:mod:`synth.spec`) in Blender and return the sample's maps.

One :class:`Renderer` owns the ``bpy`` scene of its process. Per sample it (re)uses the
rigged scan objects, replaces world, floor, skin and lights, poses the rig, places the
camera and renders:

1. the beauty pass (Cycles, the spec's spp, pixel filter, denoised) -> ``rgb``;
2. the labels. ``labels="raster"`` (default) ray-casts them (:class:`foot.geometry.raster.LabelScene`)
   from the foot exactly as Blender's armature deformed it, hidden where the leg, clutter or
   floor is hit first: pixel-centre values, the same as Blender's label pass (tested), at a
   fraction of its cost. ``labels="pass"`` renders a Blender label pass: 1 spp, point filter (0.01 px), no bounces,
   a black world, the same materials -> exact pixel-centre ``mask`` (Object Index),
   ``toc`` (AOV), ``normal``, ``depth``, never blended at the silhouette (about 15 % of the
   time per sample at 480x640, 4 spp). ``labels="single"`` instead takes the labels from the
   beauty render (TOC = AOV / coverage: foreground-only, but a footprint average, so only
   ~45 % of interior pixels are within 0.002 of the pixel-centre TOC at 160x120, 4 spp;
   see ``benchmarks/labels.py``).

Views of one scene (``camera.views_per_scene``, same seed and scene index) reuse the
prepared scene: only the camera moves (Cycles keeps its BVH: persistent data).
Every ``reset_every`` samples the whole Blender state is reset (flat memory).
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from foot.geometry.raster import LabelScene
from foot.io.exr import read_exr
from synth import blender as B
from synth.assets import ScanAsset, load_scan
from synth.config import LABEL_MODES
from synth.command_config import DatasetConfig
from synth.labels import labels_from_channels, rgb_from_channels
from synth.leg import CAP_BAND
from synth.props import add_distractors, add_leg, add_sheet, occluder_meshes, sheet_corners
from synth.rigs.armature import build_rig, pose_rig
from synth.shaders.floor import floor_material
from synth.shaders.skin import DEFAULT_SKIN, skin_material
from synth.shaders.world import add_lights, black_world, world_from_spec

FLOOR_Z = -1e-4  # metres; just under the sole so that the floor never z-fights the foot
FLOOR_SIZE = 40.0


def cap_colour(scan: ScanAsset) -> tuple[float, float, float]:
    """(r, g, b) linear RGB: the per-channel median of ``scan``'s (sRGB) texture at the UVs of
    its cap faces, linearised (the default skin tone when it has no texture)."""
    if not scan.texture or scan.uv is None or scan.face_uv is None:
        return DEFAULT_SKIN
    cap = scan.toc[scan.faces, 2].min(1) >= scan.toc[:, 2].max() - 3 * CAP_BAND
    uv = scan.uv[scan.face_uv[cap].ravel()] if cap.any() else scan.uv
    with Image.open(scan.texture) as im:
        tex = np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0
    h, w = tex.shape[:2]
    px = tex[np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1), np.clip((uv[:, 0] * w).astype(int), 0, w - 1)]
    srgb = np.median(px, axis=0)
    return tuple(float(x) for x in np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4))


def scene_key(spec: dict):
    """What identifies a training spec's scene, ``(seed, scene, width, height)`` (None for a
    spec that is its own scene)."""
    return None if spec.get("scene") is None else (spec.get("seed"), spec["scene"], spec["render"]["width"],
                                                   spec["render"]["height"])


class Renderer:
    """Stateful wrapper of this process' Blender scene.

    Args:
        labels: "raster" (exact labels ray-cast from the posed geometry), "pass" (exact
            Blender label pass) or "single" (labels from the beauty render); by default the
            dataset's (:attr:`synth.command_config.DatasetConfig.labels`).
        reset_every: reset Blender after this many samples (memory stays flat); by default
            the dataset's (:attr:`synth.command_config.DatasetConfig.reset_every`).
        quiet: silence Cycles' C-level output.
    """

    def __init__(self, labels: str = DatasetConfig.labels, reset_every: int = DatasetConfig.reset_every,
                 quiet: bool = True):
        if labels not in LABEL_MODES:
            raise ValueError(f"labels must be one of {LABEL_MODES}, got {labels!r}")
        self.labels, self.reset_every, self.quiet = labels, int(reset_every), quiet
        self._tmp = Path(tempfile.mkdtemp(prefix="synth-render-"))
        self._count = 0
        self._scans: dict[str, ScanAsset] = {}
        self._objects: dict[str, tuple] = {}
        self._dynamic: list = []
        self._floor = None
        self._prepared = self._label_scene = None
        self._cap_colours: dict[str, tuple] = {}
        self.device = None
        self._device_request = None
        self.timings: dict[str, float] = {}

    def close(self) -> None:
        """Remove the temporary folder of the renders' EXRs (Blender's scene stays)."""
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- scene state -------------------------------------------------------------------
    def _reset(self) -> None:
        B.reset()
        self._objects.clear()
        self._dynamic = []
        bpy = B.require_bpy()
        floor = B.new_mesh_object("floor", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                                                    float) * (FLOOR_SIZE / 2),
                                  np.array([[0, 1, 2], [0, 2, 3]]))
        floor.location = (0.0, 0.0, FLOOR_Z)
        floor.pass_index = 0
        self._floor = floor
        bpy.context.view_layer.update()

    def _scene_alive(self) -> bool:
        """False before the first sample or after someone else reset Blender's data."""
        try:
            return self._floor is not None and self._floor.name == "floor"
        except ReferenceError:
            return False

    def scan(self, folder: str) -> ScanAsset:
        """The scan of ``folder`` (loaded once per process)."""
        if folder not in self._scans:
            self._scans[folder] = load_scan(folder)
        return self._scans[folder]

    def _cap_colour(self, scan: ScanAsset) -> tuple[float, float, float]:
        """Linear RGB of the scan's texture around its cap (the leg's skin tone), cached."""
        if scan.folder not in self._cap_colours:
            self._cap_colours[scan.folder] = cap_colour(scan)
        return self._cap_colours[scan.folder]

    def _scan_objects(self, scan: ScanAsset):
        if scan.folder not in self._objects:
            ob = B.new_mesh_object(f"scan_{scan.id}", scan.verts, scan.faces, scan.uv, scan.face_uv, scan.toc)
            ob.pass_index = B.FOOT_INDEX
            arm = build_rig(ob, scan.joints, scan.parents, scan.weights, scan.bone_names)
            self._objects[scan.folder] = (ob, arm)
        for folder, (ob, arm) in self._objects.items():
            ob.hide_render = folder != scan.folder
        return self._objects[scan.folder]

    def _clear_dynamic(self) -> None:
        bpy = B.require_bpy()
        for ob in self._dynamic:
            bpy.data.objects.remove(ob, do_unlink=True)
        self._dynamic = []
        for coll in (bpy.data.materials, bpy.data.worlds, bpy.data.lights, bpy.data.meshes):
            for block in list(coll):
                if block.users == 0:
                    coll.remove(block)

    def prepare(self, spec: dict):
        """Build the spec's scene (foot, world, floor, skin, lights, leg, clutter, sheet) from a
        :mod:`synth.spec` job spec; return the foot object."""
        fresh = self._count % self.reset_every == 0 or not self._scene_alive()
        self._prepared = None
        if fresh:
            self._reset()
            B.purge_orphans()
        self._count += 1
        self._clear_dynamic()
        r = spec["render"]
        device = r["device"] if fresh or self._device_request != r["device"] else None
        used = B.configure_render(r["width"], r["height"], r["spp"], r["adaptive_threshold"],
                                  r["denoise"], r["max_bounces"], r["filter_width"],
                                  r["threads"], device, r["cycles_seed"])
        if used is not None:
            self.device, self._device_request = used, r["device"]
        foot = spec["foot"]
        scan = self.scan(foot["scan_folder"])
        ob, arm = self._scan_objects(scan)
        for o in (ob, arm):
            B.set_world_matrix(o, np.asarray(foot["placement"]))
        pose_rig(arm, scan.pose_map, foot["z_p"], scan.bone_names)
        sk = spec["skin"]
        ob.data.materials.clear()
        skin = skin_material(sk["texture"], sk["tint"], sk["roughness"], sk["subsurface"])
        ob.data.materials.append(skin)
        self._floor.data.materials.clear()
        self._floor.data.materials.append(floor_material(spec["floor"]))
        world_from_spec(spec["world"])
        leg = foot.get("leg")
        leg_skin = skin if leg and leg.get("uv") else skin_material(
            None, sk["tint"], sk["roughness"], sk["subsurface"], name="leg", base=self._cap_colour(scan))
        self._dynamic = (add_lights(spec["lights"]) + add_distractors(spec.get("distractors", []))
                         + add_leg(leg, leg_skin) + add_sheet(spec.get("sheet")))
        self._prepared = scene_key(spec)
        self._label_scene = None
        return ob

    def _raster(self, spec: dict):
        """The prepared scene's :class:`foot.geometry.raster.LabelScene` (posed foot as Blender
        deforms it, plus its occluders), made once per scene."""
        if self._label_scene is None:
            verts, faces = self.foot_mesh(spec)
            scan = self.scan(spec["foot"]["scan_folder"])
            self._label_scene = LabelScene(verts, faces, scan.toc, occluder_meshes(spec), floor_z=FLOOR_Z,
                                           sheet=sheet_corners(spec.get("sheet")))
        return self._label_scene

    def render_view(self, camera: dict, spec: dict) -> dict[str, np.ndarray]:
        """Render one view of the prepared scene: ``rgb`` plus the label maps (see module doc).

        ``camera`` is a ``cameras.json`` view record (K (3, 3) pixels, R (3, 3), t (3,) metres,
        OpenCV world-to-camera; width, height). Returns float32 maps ``rgb (H, W, 3)`` linear,
        ``mask (H, W)`` 0/1, ``toc (H, W, 3)``, ``normal (H, W, 3)`` unit, OpenCV camera frame,
        ``depth (H, W)`` metres, 0 off the foot; ``labels="raster"`` adds ``face (H, W)`` int32
        (-1 off the foot) and ``paper (H, W)`` 0/1, where the sheet under the foot is seen (all 0
        without a sheet). RuntimeError when Cycles writes no image."""
        K, R, t = (np.asarray(camera[k], float) for k in ("K", "R", "t"))
        B.set_camera(K, R, t, camera["width"], camera["height"])
        t0 = time.perf_counter()
        beauty = self._tmp / "beauty.exr"
        B.render_to_exr(str(beauty), self.quiet)
        self.timings["beauty_s"] = time.perf_counter() - t0
        ch = read_exr(beauty)
        maps = {"rgb": rgb_from_channels(ch, str(beauty))}
        if self.labels == "single":
            maps.update(labels_from_channels(ch, R, B.FOOT_INDEX, B.TOC_AOV, str(beauty)))
            return maps
        if self.labels == "raster":
            t0 = time.perf_counter()
            maps.update(self._raster(spec).labels(camera))
            self.timings["label_s"] = time.perf_counter() - t0
            return maps
        t0 = time.perf_counter()
        c = B.scene().cycles
        saved = (c.samples, c.filter_width, c.max_bounces, c.use_denoising, c.use_adaptive_sampling)
        c.samples, c.filter_width, c.max_bounces = 1, 0.01, 0
        c.use_denoising = c.use_adaptive_sampling = False
        sc = B.scene()
        world, sc.world = sc.world, black_world()  # labels do not see the world: skip its setup
        try:
            label = self._tmp / "label.exr"
            B.render_to_exr(str(label), self.quiet)
        finally:
            sc.world = world
            c.samples, c.filter_width, c.max_bounces, c.use_denoising, c.use_adaptive_sampling = saved
        self.timings["label_s"] = time.perf_counter() - t0
        maps.update(labels_from_channels(read_exr(label), R, B.FOOT_INDEX, B.TOC_AOV, str(label)))
        return maps

    def render(self, spec: dict) -> dict[str, np.ndarray]:
        """Render a training sample spec into maps ``rgb, mask, toc, normal, depth`` (as
        :meth:`render_view` returns them).

        A spec of the scene prepared last (same seed and scene index, see
        ``camera.views_per_scene``) only moves the camera and reseeds Cycles."""
        if self._prepared is None or self._prepared != scene_key(spec) or not self._scene_alive():
            self.prepare(spec)
        else:
            B.scene().cycles.seed = int(spec["render"]["cycles_seed"]) % (2**31)
        return self.render_view(spec["camera"], spec)

    def foot_mesh(self, spec: dict) -> tuple[np.ndarray, np.ndarray]:
        """The posed foot of a prepared spec in the world frame: (V, 3) float64 verts in metres,
        (F, 3) faces (winding flipped for a mirrored foot so normals point outwards)."""
        scan = self.scan(spec["foot"]["scan_folder"])
        ob, _ = self._objects[scan.folder]
        v = B.evaluated_vertices(ob)
        P = np.asarray(spec["foot"]["placement"])
        faces = scan.faces[:, ::-1] if np.linalg.det(P[:3, :3]) < 0 else scan.faces
        return v @ P[:3, :3].T + P[:3, 3], faces.copy()
