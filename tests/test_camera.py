"""foot.geometry.camera (OpenCV pinhole, Blender conversion) and foot.conventions (SynFoot normals)."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from foot.geometry import camera as fc
from foot.geometry.camera import Camera, intrinsics
from foot.conventions import normals_cv_from_synfoot, normals_synfoot_from_cv


def _random_camera(rng, w=64, h=48, name="v") -> Camera:
    R = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    K = intrinsics(rng.uniform(40, 90), w, h, cx=w / 2 + rng.uniform(-3, 3), cy=h / 2 + rng.uniform(-3, 3),
                   fy=rng.uniform(40, 90))
    return Camera(K=K, R=R, t=rng.normal(size=3), width=w, height=h, name=name)


def test_project_unproject_round_trip():
    rng = np.random.default_rng(1)
    cam = _random_camera(rng)
    uv = rng.uniform(0, [cam.width, cam.height], size=(50, 2))
    z = rng.uniform(0.1, 5.0, size=50)
    X = cam.unproject(uv, z)
    uv2, z2 = cam.project(X)
    np.testing.assert_allclose(uv2, uv, atol=1e-9)
    np.testing.assert_allclose(z2, z, atol=1e-12)
    np.testing.assert_allclose(cam.world_to_camera(cam.center[None])[0], 0, atol=1e-12)
    # P = K [R | t] agrees with project()
    Xh = np.concatenate([X, np.ones((50, 1))], axis=1) @ cam.P.T
    np.testing.assert_allclose(Xh[:, :2] / Xh[:, 2:], uv, atol=1e-9)


def test_pixel_centres_and_rays():
    cam = Camera(K=intrinsics(50, 4, 3), R=np.eye(3), t=np.zeros(3), width=4, height=3)
    pc = cam.pixel_centers()
    assert pc.shape == (12, 2)
    np.testing.assert_array_equal(pc[0], [0.5, 0.5])  # centre of the top-left pixel
    np.testing.assert_array_equal(pc[5], [1.5, 1.5])  # row 1, col 1 (row-major)
    o, d = cam.rays()
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1)
    uv, z = cam.project(o + d)  # rays pass through their pixel centres
    np.testing.assert_allclose(uv, pc, atol=1e-9)
    assert np.all(z > 0)


def test_scaled_is_pixel_centre_exact():
    rng = np.random.default_rng(2)
    cam = _random_camera(rng, w=64, h=48)
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (32, 24)
    X = cam.unproject(np.array([[0.0, 0.0], [64.0, 48.0], [10.0, 7.0]]), np.ones(3))
    np.testing.assert_allclose(half.project(X)[0], cam.project(X)[0] * 0.5, atol=1e-9)  # corners map to corners


def test_look_at_target_and_up():
    K = intrinsics(500, 480, 640)
    eye, target = np.array([0.4, -0.3, 0.25]), np.array([0.1, 0.0, 0.03])
    cam = Camera.look_at(eye, target, K, 480, 640)
    np.testing.assert_allclose(cam.center, eye, atol=1e-12)
    (uv,), (z,) = cam.project(target[None])
    np.testing.assert_allclose(uv, [240, 320], atol=1e-9)  # target at the principal point
    np.testing.assert_allclose(z, np.linalg.norm(target - eye))
    u_up, v_up = cam.project((target + [0, 0, 0.05])[None])[0][0]
    assert v_up < 320 and abs(u_up - 240) < 1e-6  # world up is image up (v decreases)
    rolled = Camera.look_at(eye, target, K, 480, 640, roll=np.pi / 2)
    u_r, v_r = rolled.project((target + [0, 0, 0.05])[None])[0][0]
    assert u_r > 240 and abs(v_r - 320) < 1e-6  # roll turns the image clockwise: up -> right
    with pytest.raises(ValueError, match="coincide"):
        Camera.look_at(eye, eye, K, 480, 640)
    down = Camera.look_at([0, 0, 1], [0, 0, 0], K, 480, 640)  # straight down the up axis
    np.testing.assert_allclose(down.project(np.zeros((1, 3)))[0][0], [240, 320], atol=1e-9)


def test_dict_round_trip():
    cam = _random_camera(np.random.default_rng(3), name="0007")
    back = Camera.from_dict(cam.to_dict())
    for a in ("K", "R", "t"):
        np.testing.assert_array_equal(getattr(back, a), getattr(cam, a))
    assert (back.width, back.height, back.name) == (cam.width, cam.height, "0007")
    with pytest.raises(ValueError, match="lacks"):
        Camera.from_dict({"name": "x", "K": cam.K.tolist()})


@pytest.mark.parametrize("kw, msg", [
    ({"K": np.eye(2)}, "K must have shape"),
    ({"t": np.zeros(4)}, "t must have shape"),
    ({"R": np.full((3, 3), np.nan)}, "NaN"),
    ({"R": np.diag([1.0, 1.0, 2.0])}, "rotation"),
    ({"R": np.diag([1.0, 1.0, -1.0])}, "rotation"),  # reflection
    ({"width": 0}, "positive"),
])
def test_bad_camera_inputs(kw, msg):
    args = dict(K=intrinsics(50, 8, 6), R=np.eye(3), t=np.zeros(3), width=8, height=6)
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        Camera(**args)


def test_blender_round_trip():
    rng = np.random.default_rng(4)
    for _ in range(5):
        cam = _random_camera(rng)
        M = fc.blender_from_opencv(cam.R, cam.t)
        np.testing.assert_allclose(M[3], [0, 0, 0, 1])
        np.testing.assert_allclose(M[:3, 3], cam.center, atol=1e-12)  # camera-to-world
        R2, t2 = fc.opencv_from_blender(M)
        np.testing.assert_allclose(R2, cam.R, atol=1e-12)
        np.testing.assert_allclose(t2, cam.t, atol=1e-12)


def test_blender_identity_meaning():
    """A Blender camera at the origin with identity matrix_world looks down world -Z, image-up +Y."""
    R, t = fc.opencv_from_blender(np.eye(4))
    cam = Camera(K=intrinsics(100, 64, 48), R=R, t=t, width=64, height=48)
    (uv, z) = cam.project(np.array([[0, 0, -1.0], [0, 0.1, -1.0], [0.1, 0, -1.0], [0, 0, 1.0]]))
    assert z[0] > 0 and z[3] < 0  # -Z is in front, +Z behind
    np.testing.assert_allclose(uv[0], [32, 24])
    assert uv[1, 1] < 24 and abs(uv[1, 0] - 32) < 1e-9  # world +Y is image up
    assert uv[2, 0] > 32 and abs(uv[2, 1] - 24) < 1e-9  # world +X is image right
    with pytest.raises(ValueError, match="matrix_world"):
        fc.opencv_from_blender(np.eye(3))


def test_normals_from_blender_world():
    rng = np.random.default_rng(5)
    cam = _random_camera(rng)
    n_world = rng.normal(size=(10, 3))
    M = fc.blender_from_opencv(cam.R, cam.t)
    expected = n_world @ M[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # diag(1,-1,-1) R_c2w^T n
    np.testing.assert_allclose(fc.normals_cv_from_blender_world(n_world, cam.R), expected, atol=1e-12)
    # a normal pointing from the surface to the camera has z < 0 in the camera frame
    X = cam.unproject(np.array([[20.0, 30.0]]), np.array([2.0]))[0]  # a point in front
    to_cam = (cam.center - X) / np.linalg.norm(cam.center - X)
    assert fc.normals_cv_from_blender_world(to_cam, cam.R)[2] < 0


def test_blender_intrinsics_helpers():
    K = intrinsics(500, 480, 640, cx=200, cy=340)
    assert fc.blender_lens_mm(K, 480) == pytest.approx(500 * 36 / 480)
    sx, sy = fc.blender_shift(K, 480, 640)
    assert 480 / 2 - sx * 480 == pytest.approx(200)  # cx = W/2 - shift_x W
    assert 640 / 2 + sy * 480 == pytest.approx(340)  # cy = H/2 + shift_y W
    assert fc.blender_shift(intrinsics(500, 480, 640), 480, 640) == (0.0, 0.0)


def test_synfoot_normals():
    n_cv = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], dtype=np.float32)
    n_sf = normals_synfoot_from_cv(n_cv)
    # facing the camera -> +back; image right -> -left; image down -> -up
    np.testing.assert_array_equal(n_sf, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    assert n_sf.dtype == np.float32
    rng = np.random.default_rng(6)
    n = rng.normal(size=(4, 5, 3))
    np.testing.assert_allclose(normals_cv_from_synfoot(normals_synfoot_from_cv(n)), n)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        normals_synfoot_from_cv(np.zeros((4, 2)))


@pytest.mark.blender
def test_blender_shift_matches_cycles(tmp_path):
    """Render a bright dot on the optical axis with a shifted Blender camera; find it at (cx, cy)."""
    bpy = pytest.importorskip("bpy")
    W, H = 24, 32
    K = intrinsics(25.0, W, H, cx=W / 2 - 6, cy=H / 2 + 4)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.engine, sc.cycles.samples, sc.cycles.device = "CYCLES", 1, "CPU"
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = W, H, 100
    cam = bpy.data.objects.new("c", bpy.data.cameras.new("c"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.data.sensor_fit, cam.data.sensor_width = "HORIZONTAL", 36.0
    cam.data.lens = fc.blender_lens_mm(K, W)
    cam.data.shift_x, cam.data.shift_y = fc.blender_shift(K, W, H)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.03, location=(0, 0, -1))
    mat = bpy.data.materials.new("m")
    nt = mat.node_tree
    nt.nodes.clear()
    em, out = nt.nodes.new("ShaderNodeEmission"), nt.nodes.new("ShaderNodeOutputMaterial")
    em.inputs["Strength"].default_value = 10.0
    nt.links.new(em.outputs[0], out.inputs[0])
    bpy.context.active_object.data.materials.append(mat)
    sc.render.image_settings.file_format = "PNG"
    sc.render.filepath = str(tmp_path / "r.png")
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(tmp_path / "r.png"))
    a = np.array(img.pixels[:]).reshape(H, W, 4)[::-1, :, 0]
    ii, jj = np.nonzero(a > 0.5)
    assert len(ii) > 0
    np.testing.assert_allclose([jj.mean() + 0.5, ii.mean() + 0.5], [K[0, 2], K[1, 2]], atol=0.6)
