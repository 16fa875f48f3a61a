"""Camera poses from TOC matches (photos without calibration): accuracy and the floor frame."""
from __future__ import annotations

import json

import numpy as np
import pytest

from reconstruct.poses.config import PoseConfig
from reconstruct.poses.command import PoseError, PosesArgs, recover_poses, run_poses
from reconstruct.similarity import umeyama
from tests.helpers.synthetic import ellipsoid, label_views, ring_cameras, write_scene


def rotation_deg(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def pose_errors(got, truth):
    """(max rotation error deg, max centre error mm) after the best similarity."""
    C, T = np.array([c.center for c in got]), np.array([c.center for c in truth])
    s, R, t = umeyama(C, T)
    centre = np.linalg.norm(C @ R.T * s + t - T, axis=1).max() * 1000
    rot = max(rotation_deg(a.R @ R.T, b.R) for a, b in zip(got, truth))
    return rot, centre, s


def test_poses_from_exact_toc_with_a_wrong_focal_prior():
    v, f, toc = ellipsoid(subdivisions=5)
    cams = ring_cameras(8, f=300.0, width=240, height=320)
    res = recover_poses(label_views(v, f, toc, cams), PoseConfig(), np.random.default_rng(0))
    assert res.unregistered == [] and len(res.cameras) == 8
    rot, centre, _ = pose_errors(res.cameras, cams)
    assert rot <= 0.3 and centre <= 1.0, (rot, centre)  # issue targets: 0.3 deg, 1 mm
    assert all(abs(c.K[0, 0] - 300.0) < 3.0 for c in res.cameras)  # 256 px prior refined


def test_too_few_views_name_the_problem():
    v, f, toc = ellipsoid(subdivisions=4)
    cams = ring_cameras(2, f=300.0, width=120, height=160)
    with pytest.raises(PoseError, match="at least 3 photos"):
        recover_poses(label_views(v, f, toc, cams), PoseConfig(), np.random.default_rng(0))


@pytest.fixture(scope="module")
def find_photos(tmp_path_factory):
    """A FIND foot (not the mean shape) seen by 10 ring cameras, as a folder of photos with
    oracle labels and no cameras."""
    from foot.model.numpy_model import default_model

    model = default_model()
    z_s = model.shape.latent(np.array([1.0, -0.8, 0.5]))
    verts, faces = model.posed(z_s=z_s, side="right", level=2)
    verts = verts - [0.0, 0.0, verts[:, 2].min()]
    toc = model.surface_toc(2)
    cams = ring_cameras(10, target=verts.mean(0), radius=0.42, elevations=(30.0, 55.0), f=330.0,
                        width=240, height=320)
    folder = write_scene(tmp_path_factory.mktemp("photos") / "s", verts, faces, toc, cams)
    truth = folder / "truth.json"
    truth.write_text((folder / "cameras.json").read_text())
    (folder / "cameras.json").unlink()
    return folder, cams, verts


def test_photo_folder_gets_cameras_in_the_foot_frame(find_photos):
    folder, cams, verts = find_photos
    report = run_poses(PosesArgs(scene=str(folder), inputs="oracle"))
    from foot.scene.folder import Scene

    got = Scene(folder).cameras()
    assert report["unregistered"] == [] and len(got) == 10 and report["side"] == "right"
    rot, centre, s = pose_errors(got, cams)
    assert rot <= 0.3, rot
    # the frame: metres at the mean foot's scale (this foot is not the mean), floor Z = 0, Z up
    assert abs(1 / s - 1) < 0.12, s
    C, T = np.array([c.center for c in got]), np.array([c.center for c in cams])
    assert np.abs(C[:, 2] / T[:, 2] - 1).max() < 0.15  # heights above the floor, up to scale
    assert (folder / "sparse" / "0" / "cameras.txt").is_file()
    assert "mean FIND foot" in json.loads((folder / "poses.json").read_text())["warning"]
    with pytest.raises(PoseError, match="exists"):
        run_poses(PosesArgs(scene=str(folder), inputs="oracle"))


def test_side_named_by_the_first_sure_source(foot_model):
    """The TOC orientation names the side when the share of foot pixels voting for it reaches
    side_min_prob; else the footedness maps do when their favoured side's mean probability
    (weighted by foot pixels) reaches it; else (or without maps) the TOC fit decides."""
    import numpy as np
    from foot.geometry.camera import Camera, intrinsics
    from foot.geometry.raster import render_labels
    from foot.geometry.toc import TocDecoder
    from reconstruct.poses.side import decide_side
    from reconstruct.views import view_from_maps
    cam = Camera(K=intrinsics(50.0, 20, 20), R=np.eye(3), t=np.array([0, 0, 1.0]), width=20, height=20, name="a")

    def view(p_left, pixels=100, maps=None):
        mask = np.zeros((20, 20), np.float32)
        mask.flat[:pixels] = 1
        toc = np.full((20, 20, 3), 0.5, np.float32) * mask[..., None]  # flat: no orientation
        maps = maps or {"mask": mask, "toc": toc, "normal": np.zeros((20, 20, 3), np.float32)}
        if p_left is not None:
            maps["left"] = np.where(maps["mask"] > 0, p_left, 0.5).astype(np.float32)
        return view_from_maps(maps.pop("camera", cam), maps)

    dec = TocDecoder(foot_model)
    assert abs(view(0.9).left - 0.9) < 1e-6 and view(None).left is None
    assert decide_side([view(0.9), view(0.8)], dec, 0.7)[0] == "left"
    assert decide_side([view(0.1), view(0.2)], dec, 0.7)[0] == "right"
    assert decide_side([view(0.9, 10), view(0.2, 300)], dec, 0.7)[0] == "right"  # weighted by foot pixels
    side, ev = decide_side([view(0.6), view(0.5)], dec, 0.7)
    assert side is None and ev["side_source"] == "TOC fit"  # not sure: the TOC fit decides
    side, ev = decide_side([view(None)], None, 0.7)
    assert side is None and ev["p_left"] is None and ev["p_left_orientation"] is None
    verts, faces = foot_model.posed(side="right", level=1)
    c = verts.mean(0)
    top = Camera.look_at(c + np.array([0.0, 0.0, 0.6]), c, intrinsics(120.0, 64, 80), 64, 80, name="top")
    lab = render_labels(verts, faces, foot_model.surface_toc(level=1), top)
    real = {"mask": lab["mask"], "toc": lab["toc"], "normal": lab["normal"], "camera": top}
    side, ev = decide_side([view(0.9, maps=real)], dec, 0.7)  # the orientation outranks the head
    assert side == "right" and ev["side_source"] == "TOC orientation" and ev["p_left_orientation"] < 0.05


def test_yaw_only_similarity_recovers_a_turn_and_keeps_mirror_images_apart():
    """umeyama_yaw finds scale, heading and shift exactly; a foot-like shape (a wedge:
    tall at the heel, one side taller) is not fitted by its mirror image once the rotation
    must keep the floor."""
    import numpy as np
    from reconstruct.similarity import robust_similarity, umeyama_yaw
    rng = np.random.default_rng(0)
    x = rng.uniform([0, -0.05, 0], [0.26, 0.05, 1], (2000, 3))
    x[:, 2] *= 0.09 * (1 - x[:, 0] / 0.3) * (1 + 0.5 * (x[:, 1] > 0.02))  # height falls to the toes, one side taller
    yaw = 0.7
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    y = 1.05 * x @ Rz.T + [0.1, -0.2, 0.0]
    s, R, t = umeyama_yaw(x, y)
    assert abs(s - 1.05) < 1e-9 and np.allclose(R, Rz) and np.allclose(t, [0.1, -0.2, 0.0])
    mirror = y * [1.0, -1.0, 1.0]
    _, _, _, rms_floor = robust_similarity(x, mirror, yaw_only=True)
    _, _, _, rms_same = robust_similarity(x, y, yaw_only=True)
    assert rms_same < 1e-9 and rms_floor > 0.004


def test_views_carry_the_predicted_paper_map():
    """A prediction's ``paper`` map (the paper head) reaches the view, which hands it to the
    sheet finder; a map of the wrong size or with NaN is refused naming the view and the map."""
    from foot.geometry.camera import Camera, intrinsics
    from reconstruct.views import InputError, view_from_maps
    cam = Camera(K=intrinsics(50.0, 20, 16), R=np.eye(3), t=np.array([0, 0, 1.0]), width=20, height=16, name="a")
    maps = {"mask": np.zeros((16, 20), np.float32), "toc": np.zeros((16, 20, 3), np.float32),
            "normal": np.zeros((16, 20, 3), np.float32)}
    assert view_from_maps(cam, maps).paper is None
    paper = np.random.default_rng(0).random((16, 20)).astype(np.float32)
    assert np.array_equal(view_from_maps(cam, {**maps, "paper": paper}).paper, paper)
    with pytest.raises(InputError, match="'a'.*paper"):
        view_from_maps(cam, {**maps, "paper": paper[:8]})
    with pytest.raises(InputError, match="'a'.*paper"):
        view_from_maps(cam, {**maps, "paper": np.full((16, 20), np.nan, np.float32)})
