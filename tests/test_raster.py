"""foot.geometry.raster: exact labels against analytic scenes (sphere, box, planar quad)."""
import numpy as np
import pytest
import trimesh
from matplotlib.path import Path as MplPath

from foot.geometry.camera import Camera, intrinsics
from foot.geometry.raster import LabelScene, render_labels

W, H, F_PX = 160, 120, 150.0


def _cam(eye, target=(0.0, 0.0, 0.0), w=W, h=H, f=F_PX):
    return Camera.look_at(eye, target, intrinsics(f, w, h), w, h)


def _flat_box(extents, center):
    """Box with unwelded faces, so its smooth normals equal its face normals."""
    box = trimesh.creation.box(extents=extents)
    v = box.vertices[box.faces].reshape(-1, 3) + np.asarray(center)
    return v, np.arange(len(v)).reshape(-1, 3)


def test_sphere_depth_normal_and_area():
    r, dist = 0.05, 0.30
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    cam = _cam((dist, 0.0, 0.0))
    out = render_labels(sphere.vertices, sphere.faces, sphere.vertices, cam)
    hit = out["mask"] > 0
    # analytic silhouette: a circle of radius f * r / sqrt(D^2 - r^2) pixels
    area = np.pi * (F_PX * r / np.sqrt(dist**2 - r**2)) ** 2
    assert abs(hit.sum() - area) / area < 0.01
    origins, dirs = cam.rays()
    o, d = origins[hit.ravel()], dirs[hit.ravel()]
    b = np.sum(o * d, axis=1)  # analytic ray-sphere intersection, sphere at the origin
    t = -b - np.sqrt(b**2 - (np.sum(o * o, axis=1) - r**2))
    X = o + t[:, None] * d
    err = np.abs(out["depth"][hit] - cam.world_to_camera(X)[:, 2])
    facing = -np.sum((X / r) * d, axis=1) > 0.2  # away from the grazing silhouette
    assert err[facing].max() < 1e-4 and err.max() < 1e-3  # the facets' sag, at most
    X_mesh = cam.unproject(cam.pixel_centers()[hit.ravel()], out["depth"][hit].astype(float))
    n_true = (X_mesh / np.linalg.norm(X_mesh, axis=1, keepdims=True)) @ cam.R.T
    n = out["normal"][hit]
    assert np.abs(np.linalg.norm(n, axis=1) - 1.0).max() < 1e-5
    assert np.degrees(np.arccos(np.clip(np.sum(n * n_true, 1), -1, 1))).max() < 0.5
    assert np.all(np.sum(n * (d @ cam.R.T), axis=1) < 0)  # facing the camera
    assert np.all(out["depth"][~hit] == 0) and np.all(out["face"][~hit] == -1)
    assert np.all(out["toc"][~hit] == 0) and np.all(out["normal"][~hit] == 0)
    # interpolated TOC of vertex_toc = vertices is the hit point itself (linear precision)
    assert np.abs(out["toc"][hit] - X_mesh).max() < 1e-6


def _brute_force_depth(v, f, cam):
    """Planar depth (H*W,) of the nearest hit over ALL triangles (inf where none), numpy only."""
    o, d = cam.rays()
    tri = v[f]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    best = np.full(len(d), np.inf)
    for k in range(len(f)):
        p = np.cross(d, e2[k])
        det = p @ e1[k]
        s = o - tri[k, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.sum(s * p, axis=1) / det
            q = np.cross(s, e1[k])
            w = np.sum(d * q, axis=1) / det
            t = (q @ e2[k]) / det
        ok = (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0) & (np.abs(det) > 1e-15)
        best = np.where(ok & (t < best), t, best)
    return best * (d @ cam.R.T)[:, 2]


def test_first_hit_matches_brute_force():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    v = sphere.vertices * [1.6, 1.0, 0.7]
    cam = _cam((0.2, -0.15, 0.1), w=64, h=48, f=60.0)
    out = render_labels(v, sphere.faces, v, cam)
    ref = _brute_force_depth(v, sphere.faces, cam).reshape(48, 64)
    hit = out["mask"] > 0
    assert np.array_equal(hit, np.isfinite(ref))
    assert np.abs(out["depth"][hit] - ref[hit]).max() < 1e-6


def test_numpy_engine_gives_the_same_labels(monkeypatch):
    import foot.geometry.raster
    from trimesh.ray.ray_triangle import RayMeshIntersector

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    cam = _cam((0.2, 0.1, 0.15), w=40, h=30, f=40.0)
    fast = render_labels(sphere.vertices, sphere.faces, sphere.vertices, cam)
    monkeypatch.setattr(foot.geometry.raster, "_Intersector", RayMeshIntersector)
    slow = render_labels(sphere.vertices, sphere.faces, sphere.vertices, cam)
    assert np.array_equal(fast["mask"], slow["mask"]) and fast["mask"].sum() > 100
    for key in ("depth", "toc", "normal"):
        assert np.allclose(fast[key], slow[key], atol=1e-6)


def test_box_face_exact_depth_and_normal():
    v, f = _flat_box((0.1, 0.08, 0.06), (0.0, 0.0, 0.0))
    cam = _cam((0.0, 0.0, 0.5), target=(0.0, 0.0, 0.0))  # looking straight down at the top
    out = render_labels(v, f, np.zeros_like(v), cam)
    hit = out["mask"] > 0
    assert np.allclose(out["depth"][hit], 0.5 - 0.03, atol=1e-6)
    assert np.allclose(out["normal"][hit], [0.0, 0.0, -1.0], atol=1e-6)
    # the top face projects to an exact rectangle: 0.1 x 0.08 m at 0.47 m
    w_px, h_px = F_PX * 0.1 / 0.47, F_PX * 0.08 / 0.47
    assert abs(hit.sum() - w_px * h_px) < 2 * (w_px + h_px)
    assert set(np.unique(out["mask"])) == {0.0, 1.0}


def test_toc_linear_on_planar_quad():
    v = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    A = np.array([[2.0, 0.5, 0.0], [-1.0, 3.0, 0.0], [0.0, 0.0, 1.0]])
    affine = lambda p: p @ A.T + np.array([0.5, 0.25, 0.1])  # noqa: E731
    cam = _cam((0.05, -0.25, 0.3), target=(0.0, 0.0, 0.0))
    out = render_labels(v, f, affine(v), cam)
    hit = out["mask"] > 0
    assert hit.sum() > 1000
    X = cam.unproject(cam.pixel_centers()[hit.ravel()], out["depth"][hit].astype(np.float64))
    assert np.abs(X[:, 2]).max() < 1e-6  # the hits lie on the quad's plane
    assert np.abs(out["toc"][hit] - affine(X)).max() < 1e-5
    assert set(np.unique(out["face"][hit])) == {0, 1}


def test_pixel_centre_convention():
    cam = _cam((0.0, -0.3, 0.2), target=(0.0, 0.0, 0.02))
    i, j = 37, 101
    centre = np.array([[j + 0.5, i + 0.5]])
    # a 0.4-pixel triangle centred on the centre of pixel (i, j) is seen by that pixel only
    offsets = np.array([[0.0, -0.2], [0.2, 0.15], [-0.2, 0.15]])
    v = cam.unproject(centre + offsets, np.full(3, 0.3))
    out = render_labels(v, [[0, 1, 2]], np.eye(3), cam)
    assert list(zip(*np.nonzero(out["mask"]))) == [(i, j)]
    # a vertex unprojected from a pixel centre projects back onto it
    uv, z = cam.project(cam.unproject(centre, np.array([0.3])))
    assert np.allclose(uv, centre, atol=1e-9) and np.allclose(z, 0.3)
    # and a big triangle with that vertex: the pixel's TOC is (almost) that vertex's TOC
    big = cam.unproject(np.array([[j + 0.5, i + 0.5], [j + 40.5, i + 0.5], [j + 0.5, i + 30.5]]),
                        np.full(3, 0.3))
    out = render_labels(big, [[0, 1, 2]], np.eye(3), cam)
    assert out["mask"][i, j] == 1.0
    assert np.allclose(out["toc"][i, j], [1.0, 0.0, 0.0], atol=1e-5)


def test_floor_occludes_below_plane():
    v, f = _flat_box((0.1, 0.1, 0.1), (0.0, 0.0, 0.0))  # half of it under Z = 0
    cam = _cam((0.4, 0.0, 0.15), target=(0.0, 0.0, 0.0))
    plain = render_labels(v, f, v, cam)
    floored = render_labels(v, f, v, cam, floor=True)
    assert floored["mask"].sum() < plain["mask"].sum()
    hit = floored["mask"] > 0
    X = cam.unproject(cam.pixel_centers()[hit.ravel()], floored["depth"][hit].astype(float))
    assert X[:, 2].min() > -1e-6


@pytest.mark.parametrize("case, message", [
    ("faces_out_of_range", "face indices"),
    ("nan_vertex", "NaN"),
    ("empty", "empty"),
    ("toc_shape", "vertex_toc"),
    ("camera", "Camera"),
])
def test_bad_input(case, message):
    v = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    f = np.array([[0, 1, 2]])
    toc = np.zeros((3, 3))
    cam = _cam((0.0, 0.0, 0.5))
    if case == "faces_out_of_range":
        f = np.array([[0, 1, 3]])
    elif case == "nan_vertex":
        v = v.copy()
        v[1, 0] = np.nan
    elif case == "empty":
        v, f, toc = np.zeros((0, 3)), np.zeros((0, 3), int), np.zeros((0, 3))
    elif case == "toc_shape":
        toc = np.zeros((2, 3))
    elif case == "camera":
        cam = "not a camera"
    with pytest.raises(ValueError, match=message):
        render_labels(v, f, toc, cam)


def test_model_foot_toc_decodes_to_the_hit_point():
    from foot.model.numpy_model import default_model

    model = default_model()
    cam = _cam((0.35, -0.3, 0.25), target=(0.13, 0.0, 0.03))
    out = render_labels(model.to_world(model.verts), model.faces, model.vertex_toc(), cam)
    hit = out["mask"] > 0
    assert hit.sum() > 2000
    X = cam.unproject(cam.pixel_centers()[hit.ravel()], out["depth"][hit].astype(np.float64))
    # the bare template placed in the world: TOC -> template point -> placement is the identity
    p = model.to_world(model.toc_lo + out["toc"][hit].astype(np.float64) * (model.toc_hi - model.toc_lo))
    assert np.abs(p - X).max() < 2e-5  # float32 TOC over a ~0.27 m box
    assert np.all(out["toc"][hit] >= 0) and np.all(out["toc"][hit] <= 1)


def test_paper_label_is_the_sheet_where_it_is_seen_first():
    """LabelScene's ``paper`` map: 1 where the sheet is the first surface a pixel's ray meets,
    0 where the foot or an occluder stands in front of it, outside it, and without a sheet."""
    v, f = _flat_box((0.06, 0.06, 0.06), (0.0, 0.0, 0.03))  # a block standing on the sheet
    wall_v, wall_f = _flat_box((0.3, 0.01, 0.2), (0.0, -0.2, 0.1))  # an occluder off the sheet
    sheet = np.array([[-0.1, -0.15, -5e-5], [0.1, -0.15, -5e-5], [0.1, 0.15, -5e-5], [-0.1, 0.15, -5e-5]])
    cam = _cam((0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0))
    maps = LabelScene(v, f, v, [(wall_v, wall_f)], floor_z=-1e-4, sheet=sheet).labels(cam)
    paper, foot = maps["paper"] > 0.5, maps["mask"] > 0.5
    uv, _ = cam.project(sheet)
    inside = _inside_quad(uv, cam)
    wall = LabelScene(wall_v, wall_f, wall_v, floor_z=-1e-4).labels(cam)["mask"] > 0.5
    assert foot.any() and wall.any() and not (paper & foot).any() and not (paper & wall).any()
    expected = inside & ~foot & ~wall
    assert np.mean(paper != expected) < 0.01  # only pixels the quad's edge cuts may differ
    assert paper.sum() > 0.5 * expected.sum()
    assert not LabelScene(v, f, v, floor_z=-1e-4).labels(cam)["paper"].any()
    with pytest.raises(ValueError, match="sheet"):
        LabelScene(v, f, v, sheet=sheet[:3])


def _inside_quad(uv, cam):
    """(H, W) bool: pixel centres inside the projected quad ``uv`` (4, 2)."""
    return MplPath(uv).contains_points(cam.pixel_centers()).reshape(cam.height, cam.width)
