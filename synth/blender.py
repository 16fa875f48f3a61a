"""The only adapter to Blender's Python module (``bpy``), imported lazily.

Everything that touches ``bpy`` goes through :func:`require_bpy`; the functions here build
the render-wide state (engine, passes, camera, meshes) from plain numpy/JSON values.
Frames: world is metres, Z up; camera poses come in OpenCV (R, t) and are converted only
with :func:`foot.geometry.camera.blender_from_opencv`.
"""
from __future__ import annotations

import os
import sys

import numpy as np

from foot.geometry.camera import blender_from_opencv, blender_lens_mm, blender_shift
from foot.console import silenced

#: name of the view-layer AOV that carries the per-vertex TOC (COLOR: alpha = coverage)
TOC_AOV = "TOC"
#: name of the per-vertex TOC attribute on the foot mesh
TOC_ATTR = "TOC"
#: Object Index of the foot (everything else is 0)
FOOT_INDEX = 1


def require_bpy():
    """Import and return ``bpy``, or raise a RuntimeError that says how to get it.

    bpy and pymeshlab both bundle Embree under the same soname: once pymeshlab is loaded,
    ``import bpy`` fails (undefined symbol ``rtcGetSceneTraversable``), while the other order
    works. Processes that render call this first, before any mesh processing.
    """
    try:
        import bpy  # noqa: PLC0415 - lazy on purpose: only synth renders
    except ImportError as e:
        if "rtc" in str(e) and "pymeshlab" in sys.modules:
            raise RuntimeError(
                "cannot import bpy after pymeshlab (both bundle Embree): import bpy first "
                "(synth.blender.require_bpy()) in a process that renders") from e
        raise RuntimeError(
            "synth needs Blender's Python module: `pip install bpy==5.0.1` (Python 3.11; "
            "see requirements.txt and `make setup`); on a minimal Debian it also needs "
            "libx11-6 libxrender1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1") from e
    return bpy




def reset() -> None:
    """Empty factory scene (about 0.05 s); frees every datablock of the previous scene."""
    bpy = require_bpy()
    with silenced():
        bpy.ops.wm.read_factory_settings(use_empty=True)


def purge_orphans() -> None:
    """Remove datablocks that no longer have users (materials, images, node groups...)."""
    bpy = require_bpy()
    bpy.data.orphans_purge(do_local_ids=True, do_linked_ids=True, do_recursive=True)


def scene():
    """The current ``bpy`` scene (Blender must be importable: :func:`require_bpy`)."""
    return require_bpy().context.scene


def select_device(device: str) -> str:
    """Pick Cycles' compute device: ``"cpu"``, ``"gpu"`` (error if none) or ``"auto"``.

    Returns the device actually used: ``"CPU"`` or the backend name (``"OPTIX"``, ``"CUDA"``...);
    raises RuntimeError for ``"gpu"`` when Cycles finds no GPU.
    """
    bpy = require_bpy()
    sc = scene()
    if device == "cpu":
        sc.cycles.device = "CPU"
        return "CPU"
    prefs = bpy.context.preferences.addons["cycles"].preferences
    for backend in ("OPTIX", "CUDA", "HIP", "ONEAPI", "METAL"):
        try:
            prefs.compute_device_type = backend
        except TypeError:  # backend not compiled in this build
            continue
        with silenced():  # device probing prints CUEW/HIPEW warnings from C
            prefs.refresh_devices()
        gpus = [d for d in prefs.devices if d.type == backend]
        if gpus:
            for d in prefs.devices:
                d.use = d.type == backend
            sc.cycles.device = "GPU"
            return backend
    if device == "gpu":
        raise RuntimeError("device=gpu but Cycles found no CUDA/OptiX/HIP/oneAPI/Metal GPU")
    sc.cycles.device = "CPU"
    return "CPU"


def configure_render(width: int, height: int, spp: int, adaptive_threshold: float,
                     denoise: bool, max_bounces: int, filter_width: float, threads: int,
                     device: str | None, seed: int) -> str | None:
    """Cycles engine, film, passes and output format; ``device`` (cpu/gpu/auto) is selected
    when given (None keeps the current one). Returns the device selected, or None.

    ``width`` x ``height`` pixels, ``spp`` samples per pixel, ``adaptive_threshold`` (0: off),
    ``max_bounces`` (each kind's capped at 4, volume 0), ``filter_width`` in pixels
    (Blackman-Harris), ``threads`` (0: all cores), ``seed`` Cycles' seed (mod 2**31).
    Output: 32-bit multi-layer EXR (ZIP) with the Combined, Depth, Normal, Object Index and
    TOC AOV passes."""
    sc = scene()
    sc.render.engine = "CYCLES"
    used = select_device(device) if device is not None else None
    c = sc.cycles
    c.samples = int(spp)
    c.use_adaptive_sampling = adaptive_threshold > 0
    if adaptive_threshold > 0:
        c.adaptive_threshold = float(adaptive_threshold)
    c.use_denoising = bool(denoise)
    if denoise:
        c.denoiser = "OPENIMAGEDENOISE"
        c.denoising_prefilter = "FAST"
    c.max_bounces = int(max_bounces)
    c.diffuse_bounces = min(int(max_bounces), 4)
    c.glossy_bounces = min(int(max_bounces), 4)
    c.transmission_bounces = min(int(max_bounces), 4)
    c.transparent_max_bounces = min(int(max_bounces), 4)
    c.volume_bounces = 0
    c.filter_width = float(filter_width)
    c.pixel_filter_type = "BLACKMAN_HARRIS"
    c.seed = int(seed) % (2**31)
    c.use_animated_seed = False
    r = sc.render
    r.threads_mode = "FIXED" if threads > 0 else "AUTO"
    if threads > 0:
        r.threads = int(threads)
    r.resolution_x, r.resolution_y, r.resolution_percentage = int(width), int(height), 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.film_transparent = False
    r.use_compositing = False
    r.use_persistent_data = True  # keep Cycles' scene (BVH) between the views of one scene
    r.use_sequencer = False
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    _configure_passes(sc)
    _configure_output(sc)
    return used


def _configure_passes(sc) -> None:
    vl = sc.view_layers[0]
    vl.use_pass_combined = True
    vl.use_pass_z = True
    vl.use_pass_normal = True
    vl.use_pass_object_index = True
    if TOC_AOV not in [a.name for a in vl.aovs]:
        aov = vl.aovs.add()
        aov.name = TOC_AOV
        aov.type = "COLOR"


def _configure_output(sc) -> None:
    s = sc.render.image_settings
    s.media_type = "MULTI_LAYER_IMAGE"
    s.file_format = "OPEN_EXR_MULTILAYER"
    s.color_depth = "32"
    s.exr_codec = "ZIP"
    sc.render.use_file_extension = True


def set_camera(K: np.ndarray, R: np.ndarray, t: np.ndarray, width: int, height: int):
    """Create or update the scene camera from OpenCV intrinsics/extrinsics; returns the camera object.

    ``K`` (3, 3) pixels, ``R`` (3, 3) and ``t`` (3,) metres world-to-camera (OpenCV), image
    ``width`` x ``height`` pixels. ``sensor_fit='HORIZONTAL'``, ``sensor_width=36`` mm,
    ``lens = fx*36/width``; the principal point goes to ``shift_x/shift_y`` (see
    :func:`foot.geometry.camera.blender_shift`). ValueError unless fx == fy.
    """
    bpy = require_bpy()
    K = np.asarray(K, dtype=np.float64)
    if abs(K[0, 0] - K[1, 1]) > 1e-6 * K[0, 0]:
        raise ValueError(f"Blender cameras need fx == fy, got {K[0, 0]} and {K[1, 1]}")
    sc = scene()
    cam = sc.camera
    if cam is None:
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        sc.collection.objects.link(cam)
        sc.camera = cam
    d = cam.data
    d.type = "PERSP"
    d.sensor_fit = "HORIZONTAL"
    d.sensor_width = 36.0
    d.lens = blender_lens_mm(K, width)
    d.shift_x, d.shift_y = blender_shift(K, width, height)
    d.clip_start, d.clip_end = 0.005, 200.0
    cam.matrix_world = _matrix(blender_from_opencv(R, t))
    return cam


def _matrix(m: np.ndarray):
    from mathutils import Matrix  # noqa: PLC0415 - ships with bpy

    return Matrix([list(map(float, row)) for row in np.asarray(m)])


def new_mesh_object(name: str, verts: np.ndarray, faces: np.ndarray, uv: np.ndarray | None = None,
                    face_uv: np.ndarray | None = None, toc: np.ndarray | None = None):
    """A smooth-shaded triangle mesh object linked to the scene.

    Args:
        verts: (V, 3) object-frame vertices, metres.
        faces: (F, 3) vertex indices (counter-clockwise seen from outside).
        uv: (U, 2) texture coordinates and face_uv (F, 3) indices into them, optional.
        toc: (V, 3) per-vertex TOC stored as the float point attribute ``TOC``, optional.
    Returns:
        the new object (identity world matrix, Object Index 0).
    """
    bpy = require_bpy()
    verts = np.ascontiguousarray(verts, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", verts.ravel())
    me.loops.add(faces.size)
    me.loops.foreach_set("vertex_index", faces.ravel())
    me.polygons.add(len(faces))
    me.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate(verbose=False)
    me.shade_smooth()
    if uv is not None and face_uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        corner_uv = np.asarray(uv, dtype=np.float32)[np.asarray(face_uv).ravel()]
        layer.data.foreach_set("uv", corner_uv.ravel())
    if toc is not None:
        attr = me.attributes.new(TOC_ATTR, "FLOAT_VECTOR", "POINT")
        attr.data.foreach_set("vector", np.ascontiguousarray(toc, dtype=np.float32).ravel())
    ob = bpy.data.objects.new(name, me)
    scene().collection.objects.link(ob)
    return ob


def set_world_matrix(ob, matrix: np.ndarray) -> None:
    """Set an object's (4, 4) object-to-world matrix (may include a mirror)."""
    ob.matrix_world = _matrix(matrix)


def _evaluated(ob, collection: str, attr: str) -> np.ndarray:
    """(V, 3) float64 per-vertex ``attr`` of ``mesh.<collection>`` after modifiers."""
    bpy = require_bpy()
    deps = bpy.context.evaluated_depsgraph_get()
    deps.update()
    ev = ob.evaluated_get(deps)
    me = ev.to_mesh()
    try:
        out = np.empty(len(me.vertices) * 3, dtype=np.float32)
        getattr(me, collection).foreach_get(attr, out)
    finally:
        ev.to_mesh_clear()
    return out.reshape(-1, 3).astype(np.float64)


def evaluated_vertices(ob) -> np.ndarray:
    """(V, 3) float64 object-frame vertices after modifiers (armature deformation)."""
    return _evaluated(ob, "vertices", "co")




def render_to_exr(path: str, quiet: bool = True) -> None:
    """Render the current scene with Cycles into a multi-part EXR at ``path`` (no extension
    added); RuntimeError when Cycles wrote no file there."""
    bpy = require_bpy()
    sc = scene()
    sc.render.filepath = str(path)
    sc.render.use_file_extension = False
    with silenced(quiet):
        bpy.ops.render.render(write_still=True)
    if not os.path.isfile(path):
        raise RuntimeError(f"Cycles wrote no image to {path}")
