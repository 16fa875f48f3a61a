"""foot.board and reconstruct.poses.scale: metric scale and floor from a printed ArUco frame, on
photos synthesised by ray-casting the printed sheet (no Blender), cameras in a random
similarity frame as pose recovery leaves them."""
import numpy as np
import pytest

from foot.board import BOARDS, Board, board_image
from foot.geometry.camera import Camera
from reconstruct.poses.toc_poses import _moved
from reconstruct.poses.scale import BoardError, detect_markers, fit_board
from tests.helpers.synthetic import floor_frame_errors, ring_cameras, rotation_deg

BOARD = BOARDS["aruco_a3"]


def _sheet_grey(board: Board, image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Grey values (N,) of the printed sheet at board points ``xy`` (N, 2) metres (nearest
    pixel of ``image`` from :func:`board_image`); NaN off the paper."""
    h, w = image.shape
    col = np.floor((xy[:, 0] / board.sheet_m[0] + 0.5) * w).astype(np.int64)
    row = np.floor((0.5 - xy[:, 1] / board.sheet_m[1]) * h).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = np.full(len(xy), np.nan)
    out[inside] = image[row[inside], col[inside]]
    return out


def _photo(cam: Camera, sheet: np.ndarray, rng) -> np.ndarray:
    """Grey photo of the sheet on a darker floor, with a foot-sized blob hiding its middle."""
    o, d = cam.rays()
    t = -o[:, 2] / d[:, 2]
    xy = (o + t[:, None] * d)[:, :2]
    grey = _sheet_grey(BOARD, sheet, xy)
    grey = np.where(np.isnan(grey), 90.0, grey)
    foot = (xy[:, 0] / 0.13) ** 2 + (xy[:, 1] / 0.05) ** 2 < 1
    grey[foot & (t > 0)] = 160.0
    img = grey.reshape(cam.height, cam.width) + rng.normal(0, 2.0, (cam.height, cam.width))
    return np.clip(img, 0, 255).astype(np.uint8)


def test_board_geometry():
    c = BOARD.corners()
    assert c.shape == (len(BOARD.ids), 4, 3) and np.all(c[..., 2] == 0)
    side = np.linalg.norm(c[:, 1] - c[:, 0], axis=1)
    assert np.allclose(side, BOARD.marker_m)
    assert np.all(np.abs(c[..., 0]) <= BOARD.sheet_m[0] / 2) and np.all(np.abs(c[..., 1]) <= BOARD.sheet_m[1] / 2)
    assert len({tuple(x) for x in BOARD.centres().round(6)}) == len(BOARD.ids)  # no marker twice


def test_scale_and_floor_from_the_board():
    rng = np.random.default_rng(0)
    sheet = board_image(BOARD)
    cams = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.5, elevations=(40.0, 60.0))
    photos = [_photo(c, sheet, rng) for c in cams]
    detections = [detect_markers(p, BOARD) for p in photos]
    assert min(len(d) for d in detections) >= 4
    # pose recovery's frame: scaled by 3.7, rotated, shifted
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    a = 0.9
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    moved_cams = [_moved(c, 3.7, R, np.array([0.2, 1.0, -0.4])) for c in cams]
    fit = fit_board(moved_cams, detections, BOARD)
    assert abs(fit.scale * 3.7 - 1.0) < 0.005  # scale error <= 0.5 %
    true = np.array([c.center for c in cams])
    moved = 3.7 * true @ R.T + np.array([0.2, 1.0, -0.4])
    back = fit.apply(moved)
    assert np.abs(back - true).max() < 0.003  # camera centres back within 3 mm
    up = fit.R @ (R @ np.array([0.0, 0.0, 1.0]))
    assert np.degrees(np.arccos(np.clip(up[2], -1, 1))) < 0.5  # floor tilt <= 0.5 deg
    assert fit.rms_mm < 0.5


def test_too_few_markers_is_a_clear_error():
    cams = ring_cameras(2, target=(0.0, 0.0, 0.0))
    with pytest.raises(BoardError, match="markers seen in two or more photos"):
        fit_board(cams, [{0: np.zeros((4, 2))}, {}], BOARD)


def test_poses_with_the_board_in_view_are_metric(tmp_path):
    """Photos of a FIND foot standing on the board, no cameras: run_poses(board=...) puts
    the recovered cameras at the true scale and height above the floor."""
    from PIL import Image

    from foot.model.numpy_model import default_model
    from foot.scene.folder import Scene
    from reconstruct.poses.command import PosesArgs, run_poses
    from tests.helpers.synthetic import write_scene

    model = default_model()
    verts, faces = model.posed(z_s=model.shape.latent(np.array([1.0, -0.8, 0.5])), side="right", level=2)
    verts = verts - [verts[:, 0].mean(), verts[:, 1].mean(), verts[:, 2].min()]
    cams = ring_cameras(10, target=(0.0, 0.0, 0.04), radius=0.5, elevations=(35.0, 55.0), f=420.0,
                        width=360, height=480)
    folder = write_scene(tmp_path / "s", verts, faces, model.surface_toc(2), cams, gt_mesh=False)
    (folder / "cameras.json").unlink()
    (folder / "images").mkdir()
    rng, sheet = np.random.default_rng(2), board_image(BOARD)
    for c in cams:
        Image.fromarray(_photo(c, sheet, rng)).save(folder / "images" / f"{c.name}.png")
    report = run_poses(PosesArgs(scene=str(folder), inputs="oracle", board="aruco_a3"))
    assert report["scale_source"] == "board aruco_a3" and report["warning"] is None
    err = floor_frame_errors({c.name: c for c in Scene(folder).cameras()}, cams)
    assert err["pair"] < 0.005  # lengths within 0.5 %
    assert err["height_m"] < 0.002  # heights above the floor within 2 mm
    assert err["tilt_deg"] < 0.5, err  # floor tilt <= 0.5 deg


def test_cameras_from_the_board_alone():
    """Planar calibration on the marker corners: the true poses and focal length back from a
    focal prior 15 % off, in the board frame itself (no similarity), and a view showing too
    few markers is named."""
    from reconstruct.poses.scale import board_cameras

    rng = np.random.default_rng(3)
    sheet = board_image(BOARD)
    cams = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.5, elevations=(35.0, 60.0), f=420.0,
                        width=360, height=480)
    detections = [detect_markers(_photo(c, sheet, rng), BOARD) for c in cams]
    detections[3] = dict(list(detections[3].items())[:2])  # as if the sheet were mostly hidden
    sizes = [(c.name, c.width, c.height) for c in cams]
    got = board_cameras(sizes, detections, BOARD, [1.15 * 420.0] * len(cams))
    assert got.unposed == [cams[3].name] and len(got.cameras) == 7
    truth = {c.name: c for c in cams}
    for c in got.cameras:
        assert rotation_deg(c.R, truth[c.name].R) < 0.1
        assert np.linalg.norm(c.center - truth[c.name].center) < 0.001  # within 1 mm
        assert abs(c.K[0, 0] / 420.0 - 1) < 0.01
    assert got.rms_px < 1.0  # the synthetic photo samples the sheet at its nearest pixel


def test_cameras_from_the_board_need_two_views():
    from reconstruct.poses.scale import board_cameras

    with pytest.raises(BoardError, match="photos show 4 or more markers"):
        board_cameras([("a", 100, 100), ("b", 100, 100)], [{0: np.zeros((4, 2))}, {}], BOARD, [80.0, 80.0])


def test_board_poses_do_not_need_a_fine_toc(tmp_path):
    """With the board in view the cameras come from its markers: a TOC 30x coarser than the
    matching tolerance (as today's predictions are) still gives poses within the issue's
    1 deg / 5 mm, and only the foot's heading about Z is taken from the TOC."""
    from PIL import Image

    from foot.model.numpy_model import default_model
    from foot.scene.folder import Scene
    from reconstruct.poses.command import PosesArgs, run_poses
    from tests.helpers.synthetic import write_coarse_predictions, write_scene

    model = default_model()
    verts, faces = model.posed(z_s=model.shape.latent(np.array([-0.5, 0.7, 0.2])), side="left", level=2)
    verts = verts - [verts[:, 0].mean(), verts[:, 1].mean(), verts[:, 2].min()]
    cams = ring_cameras(9, target=(0.0, 0.0, 0.04), radius=0.5, elevations=(35.0, 55.0), f=420.0,
                        width=360, height=480)
    folder = write_scene(tmp_path / "s", verts, faces, model.surface_toc(2), cams, gt_mesh=False)
    rng, sheet = np.random.default_rng(5), board_image(BOARD)
    write_coarse_predictions(folder, cams, rng)
    (folder / "images").mkdir()
    for c in cams:
        Image.fromarray(_photo(c, sheet, rng)).save(folder / "images" / f"{c.name}.png")
    (folder / "cameras.json").unlink()
    report = run_poses(PosesArgs(scene=str(folder), inputs="pred", board="aruco_a3"))
    assert report["pose_source"] == "board aruco_a3" and report["side"] == "left"
    got = {c.name: c for c in Scene(folder).cameras()}
    C = np.array([got[c.name].center for c in cams])
    T = np.array([c.center for c in cams])
    # the frame is the board's turned about Z to the foot's heading: a rigid motion, no scale
    yaw = [np.arctan2(*(got[c.name].R.T @ c.R)[[1, 0], 0]) for c in cams]
    assert np.ptp(yaw) < np.deg2rad(0.2)
    assert abs(np.degrees(np.median(yaw))) < 10  # the heading from a coarse TOC
    assert np.abs(C[:, 2] - T[:, 2]).max() < 0.001  # heights above the floor within 1 mm
    Rz = got[cams[0].name].R.T @ cams[0].R
    aligned = C @ Rz  # Rz.T applied to each centre: back to the true frame
    shift = (T - aligned).mean(0)
    assert np.linalg.norm(aligned + shift - T, axis=1).max() < 0.005  # centres within 5 mm
    assert max(rotation_deg(got[c.name].R @ Rz, c.R) for c in cams) < 1.0
