"""reconstruct.poses.sheet: the corners of a plain A4 sheet under the foot, found to a fraction of
a pixel on photos synthesised by ray-casting the floor (no Blender), and ordered by the foot."""
import json
import subprocess
import sys

import numpy as np
import pytest

from foot.geometry.camera import Camera
from reconstruct.poses.config import SheetConfig
from reconstruct.poses.sheet import (SheetSighting, _holds, _in_runs, _signed_area, detect_sheet, find_sheet,
                                     order_by_foot, paper_score)
from reconstruct.poses.sheet_outline import bright, sheet_regions
from tests.helpers.synthetic import ring_cameras

A4 = (0.297, 0.210)


def sheet_corners(size=A4) -> np.ndarray:
    L, W = size
    return np.array([[-L / 2, -W / 2, 0], [L / 2, -W / 2, 0], [L / 2, W / 2, 0], [-L / 2, W / 2, 0]])


def floor_colour(xy: np.ndarray, floor: str) -> np.ndarray:
    """(N, 3) floor RGB at world points (N, 2): "brown" (plain dark), "bricks" (pale blue
    6 x 3 cm bricks, staggered, in 6 mm pink mortar: as bright and plain as paper inside) or
    "pebbles" (dark pebbles in mortar the paper's own white, joined to it all round)."""
    if floor == "brown":
        return np.broadcast_to([120.0, 85.0, 60.0], (len(xy), 3))
    if floor == "pebbles":  # dark pebbles 2 cm across set in mortar as white as the paper
        cell = np.mod(xy / 0.026, 1.0) - 0.5
        pebble = np.hypot(cell[:, 0] * 1.2, cell[:, 1]) < 0.36
        return np.where(pebble[:, None], [95.0, 80.0, 70.0], [236.0, 233.0, 229.0])
    row = np.floor(xy[:, 1] / 0.036)
    u, v = np.mod(xy[:, 0] / 0.066 + 0.5 * row, 1.0), np.mod(xy[:, 1] / 0.036, 1.0)
    mortar = (u < 0.09) | (v < 0.16)
    return np.where(mortar[:, None], [225.0, 140.0, 200.0], [196.0, 210.0, 236.0])


def sheet_photo(cam: Camera, rng, size=A4, supersample: int = 3, foot_y: float | None = -0.02,
                foot_mask: np.ndarray | None = None, floor: str = "brown",
                skin=(210.0, 160.0, 130.0)) -> np.ndarray:
    """RGB photo: white paper on a ``floor`` (:func:`floor_colour`), a skin-coloured foot
    standing on it (an ellipse, heel at -X, centred at ``foot_y`` across the sheet, 12 cm
    wide; None = none), or painted where ``foot_mask`` (H, W) is set; box-filtered over
    sub-pixel rays."""
    L, W = size
    acc = np.zeros((cam.height, cam.width, 3))
    for i in range(supersample):
        for j in range(supersample):
            off = (np.array([j, i]) + 0.5) / supersample - 0.5
            o, d = cam.rays()  # rays through pixel centres, shifted below
            uv = cam.pixel_centers().reshape(-1, 2) + off
            d = cam.pixel_rays_camera(uv) @ cam.R  # camera -> world directions
            t = -o[:, 2] / d[:, 2]
            xy = (o + t[:, None] * d)[:, :2]
            paper = (np.abs(xy[:, 0]) < L / 2) & (np.abs(xy[:, 1]) < W / 2)
            foot = (np.zeros(len(xy), bool) if foot_y is None else
                    ((xy[:, 0] + 0.005) / 0.125) ** 2 + ((xy[:, 1] - foot_y) / 0.06) ** 2 < 1)
            rgb = np.where(paper[:, None], [235.0, 232.0, 228.0], floor_colour(xy, floor))
            rgb = np.where(foot[:, None], skin, rgb)
            acc += rgb.reshape(cam.height, cam.width, 3)
    img = acc / supersample ** 2
    if foot_mask is not None:
        img[foot_mask] = skin
    img = img + rng.normal(0, 2.0, acc.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_corner_order_of_a_sheet_seen_from_above_is_positive():
    for c in ring_cameras(6, target=(0, 0, 0), elevations=(30.0, 70.0)):
        assert _signed_area(c.project(sheet_corners())[0]) > 0


@pytest.mark.parametrize("k", [0, 3, 5, 6])
def test_sheet_corners_to_a_fraction_of_a_pixel(k):
    rng = np.random.default_rng(k)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[k]
    got = detect_sheet(sheet_photo(cam, rng))
    assert got is not None
    truth = cam.project(sheet_corners())[0]
    heel, toe = cam.project(np.array([[-0.12, 0.0, 0.03], [0.12, 0.0, 0.01]]))[0]
    ordered = order_by_foot(got, A4, heel, toe)
    err = np.linalg.norm(ordered - truth, axis=1)
    assert err.max() < 0.5, err  # sub-pixel on every corner, in the sheet's own order


def test_a_side_the_foot_hides_is_reported_hidden():
    """A foot over most of one long side (and so over its corners' neighbourhood): no four
    corners, but the three sides seen, each on its true line to a fraction of a pixel, and
    the hidden one in its place in the cyclic order."""
    rng = np.random.default_rng(1)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[1]
    photo = sheet_photo(cam, rng, foot_y=-0.085)
    assert detect_sheet(photo) is None
    got = find_sheet(photo)
    assert got.seen == 3
    truth = cam.project(sheet_corners())[0]
    for i, pts in enumerate(got.edges):
        if pts is None:
            continue
        dist = [_line_distance(pts, truth[k], truth[(k + 1) % 4]) for k in range(4)]
        assert min(dist) < 0.3, dist
    hidden = got.edges.index(None)  # the long side at -Y, between the two short sides
    near = [int(np.argmin([_line_distance(got.edges[(hidden + j) % 4], truth[k], truth[(k + 1) % 4])
                           for k in range(4)])) for j in (1, 3)]
    assert sorted(near) == [1, 3]
    assert detect_sheet(sheet_photo(cam, rng)) is not None  # the same view, the foot in the middle


@pytest.mark.parametrize("k", [1, 4, 6])
def test_sheet_on_a_bright_brick_floor(k):
    """Pale bricks as bright and plain as the paper touch it all round (the held-out pastel
    floor that hid the sheet in 7 of 12 photos): the corners are still sub-pixel, found among
    the brighter of the lit pixels."""
    rng = np.random.default_rng(k)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[k]
    photo = sheet_photo(cam, rng, floor="bricks")
    heel, toe = cam.project(np.array([[-0.12, 0.0, 0.03], [0.12, 0.0, 0.01]]))[0]
    foot = (np.linalg.norm(cam.pixel_centers() - (heel + toe) / 2, axis=-1) < 10).reshape(cam.height, cam.width)
    got = detect_sheet(photo, foot=foot)
    assert got is not None
    err = np.linalg.norm(order_by_foot(got, A4, heel, toe) - cam.project(sheet_corners())[0], axis=1)
    assert err.max() < 0.5, err


def test_sheet_in_white_mortar_from_the_predicted_paper():
    """Pebbles set in mortar as white as the paper (the held-out pebble floor where the sheet
    was found in 2 of 12 photos): the bright pixels run from the paper into the mortar and no
    sheet comes out of them, but the predictor's paper mask outlines it, and the sides are
    still placed on the photo's colours to two pixels (where mortar touches the paper its edge
    has no contrast, so the pebbles just beyond it place the side there: about 1.8 px out here,
    against a fraction of a pixel where the floor differs from the paper)."""
    rng = np.random.default_rng(2)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[2]
    photo = sheet_photo(cam, rng, floor="pebbles")
    heel, toe = cam.project(np.array([[-0.12, 0.0, 0.03], [0.12, 0.0, 0.01]]))[0]
    uv = cam.pixel_centers().reshape(-1, 2)
    o, _ = cam.rays()
    d = cam.pixel_rays_camera(uv) @ cam.R
    xy = (o + (-o[:, 2] / d[:, 2])[:, None] * d)[:, :2]
    foot = (((xy[:, 0] + 0.005) / 0.125) ** 2 + ((xy[:, 1] + 0.02) / 0.06) ** 2 < 1).reshape(cam.height, cam.width)
    paper = ((np.abs(xy[:, 0]) < A4[0] / 2) & (np.abs(xy[:, 1]) < A4[1] / 2)).reshape(cam.height, cam.width) & ~foot
    assert detect_sheet(photo, foot=foot) is None  # the white mortar joins the paper
    got = detect_sheet(photo, foot=foot, paper=paper)
    assert got is not None
    err = np.linalg.norm(order_by_foot(got, A4, heel, toe) - cam.project(sheet_corners())[0], axis=1)
    assert err.max() < 2.5, err


def test_a_pale_foot_and_bare_leg_do_not_join_the_sheet():
    """A foot and a bare leg as pale and plain as the paper: lit, the foot joins the paper to
    the leg rising beyond the far side, so the bright region's outline runs up the leg; the
    sheet's free sides are still found on their true lines. (The Blender scene this stands
    for, photos_unseen s7009, is harder: there the joined region hid the sheet in 5 of 11
    photos with the true masks, and looking first among the bright pixels less the foot
    finds it in all 11; this synthetic photo passes either way.)"""
    rng = np.random.default_rng(4)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[6]  # from the sheet's -Y side
    pale = (236.0, 232.0, 226.0)
    photo = sheet_photo(cam, rng, foot_y=0.09, skin=pale)  # the foot over the far long side
    uv = cam.pixel_centers().reshape(-1, 2)
    o, _ = cam.rays()
    d = cam.pixel_rays_camera(uv) @ cam.R
    xy = (o + (-o[:, 2] / d[:, 2])[:, None] * d)[:, :2]
    foot = (((xy[:, 0] + 0.005) / 0.125) ** 2 + ((xy[:, 1] - 0.09) / 0.06) ** 2 < 1).reshape(cam.height, cam.width)
    base, top = cam.project(np.array([[-0.005, 0.13, 0.0], [-0.005, 0.13, 0.6]]))[0]  # the shin, straight up
    rows, cols = np.arange(cam.height)[:, None] + 0.5, np.arange(cam.width)[None, :] + 0.5
    t = (rows - base[1]) / (top[1] - base[1])
    leg = (t > 0) & (np.abs(cols - (base[0] + t * (top[0] - base[0]))) < 25)
    photo[leg & ~foot] = pale
    lit = bright(paper_score(photo, SheetConfig()))
    joined = sheet_regions(paper_score(photo, SheetConfig()), lit, SheetConfig(), foot & ~lit)[0]
    assert (joined & leg & ~foot).any()  # the bright region runs from the paper up the leg
    _assert_sides_on_the_sheet(find_sheet(photo, foot=foot), cam, 0.3)


def _assert_sides_on_the_sheet(got, cam, tol_px: float) -> None:
    """Three or more sides found, each side's points within ``tol_px`` (median) of a true side."""
    assert got is not None and got.seen >= 3
    truth = cam.project(sheet_corners())[0]
    for pts in got.edges:
        if pts is not None:
            assert min(_line_distance(pts, truth[k], truth[(k + 1) % 4]) for k in range(4)) < tol_px


def _line_distance(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = (b - a) / np.linalg.norm(b - a)
    return float(np.median(np.abs((pts - a) @ np.array([-d[1], d[0]]))))


def test_paper_candidates_plainest_first_each_alone():
    """Plain regions by the foot are candidates, plainest first and not merged with one much
    duller (a distant glossy floor) or much brighter (a hazy far floor)."""
    score = np.zeros((200, 300))
    score[100:180, 40:260] = 0.9  # the paper
    score[0:60, :] = 0.5  # the far floor, plain but duller
    foot = np.zeros((200, 300), bool)
    foot[30:120, 120:180] = True  # the leg crosses the far floor, the foot stands on the paper
    first, second = sheet_regions(score, bright(score), SheetConfig(), foot)
    assert first[150, 100] and not first[20, 100]
    assert second[20, 100] and not second[150, 100]


def test_a_plainer_far_floor_does_not_hide_the_paper():
    """A hazy far floor plainer than the paper, by the leg: the sheet is still found (the
    far floor has no sides of a sheet)."""
    rng = np.random.default_rng(3)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(35.0, 60.0), f=420.0,
                       width=360, height=480)[0]
    mask = np.zeros((cam.height, cam.width), bool)
    mask[230:290, 120:240] = True  # the foot on the paper
    mask[0:260, 170:200] = True  # and the leg, up across the far floor
    photo = sheet_photo(cam, rng, foot_y=None, foot_mask=mask)
    far = np.zeros(mask.shape, bool)
    far[:80] = True  # the far floor, hazy white and plain, with a ragged lower edge
    far[80:100] = rng.random((20, mask.shape[1])) < 0.5
    photo[far & ~mask] = 250
    truth = cam.project(sheet_corners())[0]
    got = detect_sheet(photo, foot=mask)
    assert got is not None
    assert min(np.abs(np.roll(got, -k, axis=0) - truth).max() for k in range(4)) < 0.5


def test_no_sheet_is_none():
    rng = np.random.default_rng(0)
    floor = np.clip(rng.normal(100, 10, (120, 160, 3)), 0, 255).astype(np.uint8)
    assert detect_sheet(floor) is None


def test_poses_scale_and_floor_from_a_plain_a4_sheet(tmp_path):
    """Photos of a FIND foot on an A4 sheet, no cameras, TOC 30x coarser than matching needs:
    ``python -m reconstruct.poses board=a4`` poses the photos from the sheet's edges (those
    where the foot hides a side too), within the issue's 1 deg / 5 mm, lengths within 0.5 %
    and the floor within 0.5 deg. TOC poses fail on such a TOC, so this also runs the
    fallback from the command line."""
    from PIL import Image

    from foot.model.numpy_model import default_model
    from foot.scene.folder import Scene
    from tests.helpers.synthetic import floor_frame_errors, rotation_deg, write_coarse_predictions, write_scene

    model = default_model()
    verts, faces = model.posed(z_s=model.shape.latent(np.array([0.4, 0.2, -0.6])), side="right", level=2)
    verts = verts - [verts[:, 0].mean(), verts[:, 1].mean(), verts[:, 2].min()]
    cams = ring_cameras(10, target=(0.0, 0.0, 0.04), radius=0.55, elevations=(40.0, 60.0), f=420.0,
                        width=360, height=480)
    folder = write_scene(tmp_path / "s", verts, faces, model.surface_toc(2), cams, gt_mesh=False)
    rng = np.random.default_rng(7)
    (folder / "images").mkdir()
    for c in cams:  # one view at a time: its coarse TOC, then its photo
        mask = write_coarse_predictions(folder, [c], rng)[c.name]
        Image.fromarray(sheet_photo(c, rng, foot_y=None, foot_mask=mask)).save(folder / "images" / f"{c.name}.png")
    (folder / "cameras.json").unlink()
    done = subprocess.run([sys.executable, "-m", "reconstruct.poses", f"scene={folder}", "inputs=pred", "board=a4"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads((folder / "poses.json").read_text())
    hidden = sum(1 for v in report["board_seen"].values() if v == 3)
    assert report["pose_source"] == "board a4" and len(report["registered"]) >= 8 and hidden, report
    assert sorted(report["registered"] + report["unregistered"]) == [c.name for c in cams]
    got = {c.name: c for c in Scene(folder).cameras()}
    cams = [c for c in cams if c.name in got]
    err = floor_frame_errors(got, cams)
    assert err["pair"] < 0.005  # lengths within 0.5 %
    assert err["height_m"] < 0.002  # heights above the floor within 2 mm
    assert err["tilt_deg"] < 0.5, err
    C = np.array([got[c.name].center for c in cams])
    T = np.array([c.center for c in cams])
    Rz = got[cams[0].name].R.T @ cams[0].R  # the heading about Z is the foot's
    back = C @ Rz
    back += (T - back).mean(0)
    assert np.linalg.norm(back - T, axis=1).max() < 0.005  # centres within 5 mm
    rot = [rotation_deg(got[c.name].R @ Rz, c.R) for c in cams]
    assert max(rot) < 1.0, rot


def test_the_whole_sheet_not_the_piece_between_foot_and_leg(monkeypatch):
    """The foot standing across the paper cuts off a small piece, and the trouser above it
    (a straight edge) makes that piece three-sided. When that piece is the first candidate
    (plainer than the rest, as under a shading foot), the sheet found is still the whole
    one: of the candidates with three sides, the one whose sides are longest."""
    from PIL import Image, ImageDraw

    import reconstruct.poses.sheet as sheet_module

    rng = np.random.default_rng(3)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(60.0,), f=420.0,
                       width=360, height=480)[0]
    photo = sheet_photo(cam, rng, foot_y=None)

    def area(pts):
        im = Image.new("L", (cam.width, cam.height))
        ImageDraw.Draw(im).polygon([tuple(p) for p in cam.project(np.c_[pts, np.zeros(len(pts))])[0]], fill=1)
        return np.asarray(im) > 0

    foot = area(np.array([[0.06, -0.12], [0.10, -0.12], [0.10, 0.12], [0.06, 0.12]]))
    leg = area(np.array([[0.09, 0.0], [0.16, 0.0], [0.16, 0.12], [0.09, 0.12]]))
    photo[foot] = [210, 160, 130]
    photo[leg] = [60, 70, 65]
    regions = sheet_module.sheet_regions

    def piece_first(score, level, cfg, on_foot=None):
        found = regions(score, level, cfg, on_foot)
        piece = found[0] & area(np.array([[0.09, -0.11], [0.16, -0.11], [0.16, 0.11], [0.09, 0.11]]))
        return [piece] + found

    monkeypatch.setattr(sheet_module, "sheet_regions", piece_first)
    _assert_sides_on_the_sheet(find_sheet(photo, foot=foot), cam, 0.5)


def test_the_whole_sheet_not_the_piece_the_predicted_paper_outlines():
    """The predictor's paper mask stops where the foot or the leg cuts the sheet (a strip
    beside the foot): the strip's outline has a false side along the mask's edge, while the
    bright pixels outline the whole sheet, which holds that strip. The whole sheet is found,
    four-sided, every side on a true side (the end-to-end A4 scene with photo_v15: five
    three-sided photos left out for the strip's sides)."""
    rng = np.random.default_rng(5)
    cam = ring_cameras(8, target=(0.0, 0.0, 0.0), radius=0.55, elevations=(60.0,), f=420.0,
                       width=360, height=480)[0]
    photo = sheet_photo(cam, rng)
    uv = cam.pixel_centers().reshape(-1, 2)
    o, _ = cam.rays()
    d = cam.pixel_rays_camera(uv) @ cam.R
    xy = (o + (-o[:, 2] / d[:, 2])[:, None] * d)[:, :2]
    foot = (((xy[:, 0] + 0.005) / 0.125) ** 2 + ((xy[:, 1] + 0.02) / 0.06) ** 2 < 1).reshape(cam.height, cam.width)
    strip = ((np.abs(xy[:, 0]) < A4[0] / 2) & (xy[:, 1] > 0.05) & (xy[:, 1] < A4[1] / 2)).reshape(cam.height,
                                                                                                 cam.width)
    got = find_sheet(photo, foot=foot, paper=strip)
    assert got.seen == 4
    _assert_sides_on_the_sheet(got, cam, 0.5)


def test_a_pale_floor_outline_does_not_replace_the_predicted_paper():
    """An outline found among the bright pixels replaces the predicted paper's only when it
    holds that paper and paper and foot fill it: one twice the sheet's size (a pale floor
    joined to the paper) does not, nor one beside the paper, nor one with shorter sides."""
    def sighting(x0, y0, x1, y1, seen=4):
        quad = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)
        return SheetSighting(quad, tuple(np.zeros((3, 2)) if i < seen else None for i in range(4)))

    paper = np.zeros((200, 300), bool)
    paper[50:150, 50:200] = True
    foot = np.zeros_like(paper)
    foot[80:120, 90:160] = True
    paper &= ~foot
    piece = sighting(50, 50, 200, 80, seen=3)
    cfg = SheetConfig()
    assert _holds(sighting(48, 48, 202, 152), piece, paper, foot, cfg)  # the whole sheet
    assert not _holds(sighting(0, 0, 300, 200), piece, paper, foot, cfg)  # the floor joined to it
    assert not _holds(sighting(60, 120, 290, 190), piece, paper, foot, cfg)  # beside the piece
    assert not _holds(sighting(50, 50, 120, 80), piece, paper, foot, cfg)  # shorter sides


def test_stray_edge_points_beyond_a_gap_are_left_out():
    """A side's points in one long run and a few strays far along it (a shadow's outline past
    where the foot hides the side) keep the run alone; a side broken all along into short
    pieces (paper against white mortar) keeps every piece."""
    run_and_strays = np.r_[np.arange(20), [40, 41, 43]]
    assert _in_runs(run_and_strays, gap=3, min_run=6).tolist() == [True] * 20 + [False] * 3
    pieces = np.concatenate([np.arange(k, k + 3) for k in range(0, 60, 8)])
    assert _in_runs(pieces, gap=3, min_run=6).all()
    assert _in_runs(np.zeros(0, int), gap=3, min_run=6).shape == (0,)
