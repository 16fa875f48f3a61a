"""reconstruct.poses.flip: a camera turned 180 deg about the sheet's centre (the rectangle's
own symmetry) is found from the foot's silhouettes alone and turned back."""
import numpy as np

from foot.geometry.raster import render_labels
from reconstruct.poses.flip import check_turns, choose_quarters, hull_points, silhouette_iou, turned
from tests.helpers.synthetic import ring_cameras

A4 = (0.297, 0.210)


def _scene(foot_model, n=10):
    """A right FIND foot standing centred on the sheet (its heel-to-toe middle at the origin)
    and ``n`` ring cameras around it, with their exact masks."""
    verts, faces = foot_model.posed(side="right", level=1)
    lo, hi = verts.min(0), verts.max(0)
    verts = verts - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    cams = ring_cameras(n, target=(0.0, 0.0, 0.03), radius=0.5, elevations=(30.0, 55.0), f=300.0,
                        width=240, height=320)
    masks = [render_labels(verts, faces, foot_model.surface_toc(level=1), c)["mask"] > 0.5 for c in cams]
    return cams, masks


def test_turning_is_the_sheets_symmetry():
    cam = ring_cameras(1, target=(0.0, 0.0, 0.0))[0]
    corners = np.array([[-A4[0] / 2, -A4[1] / 2, 0], [A4[0] / 2, -A4[1] / 2, 0], [A4[0] / 2, A4[1] / 2, 0],
                        [-A4[0] / 2, A4[1] / 2, 0]])
    a, b = cam.project(corners)[0], turned(cam).project(corners)[0]
    np.testing.assert_allclose(b, a[[2, 3, 0, 1]], atol=1e-9)  # the same rectangle, its ends swapped
    np.testing.assert_allclose(turned(turned(cam)).R, cam.R)


def test_a_turned_camera_is_turned_back_and_the_right_ones_stay(foot_model):
    cams, masks = _scene(foot_model)
    same, report, judged = check_turns(cams, masks, A4, margin=0.1, min_hull_iou=0.6)
    assert judged and not any(r["turned"] for r in report.values())
    assert all(np.allclose(a.R, b.R) for a, b in zip(same, cams))
    assert min(r["iou"] for r in report.values()) > 0.6
    wrong = list(cams)
    for k in (0, 2, 5):  # views from the toes' end, the side and the heel's end
        wrong[k] = turned(cams[k])
    fixed, report, _ = check_turns(wrong, masks, A4, margin=0.1, min_hull_iou=0.6)
    assert all(np.allclose(a.R, b.R) for a, b in zip(fixed, cams))
    assert {name for name, r in report.items() if r["turned"]} == {cams[0].name, cams[2].name, cams[5].name}


def test_the_hull_lies_on_the_foot_and_scores_its_own_views(foot_model):
    cams, masks = _scene(foot_model, n=8)
    pts = hull_points(cams[1:], masks[1:], A4)
    assert len(pts) > 100 and pts[:, 2].max() < 0.12
    assert silhouette_iou(cams[0], masks[0], pts) > silhouette_iou(turned(cams[0]), masks[0], pts) + 0.15
    assert check_turns(cams[:3], masks[:3], A4, margin=0.1, min_hull_iou=0.6) == (cams[:3], {}, False)  # too few to carve


def test_a_mask_that_is_no_foot_fits_neither_way(foot_model):
    """A view whose mask is elsewhere (a mask up the shin, a misread photo) fits the others'
    hull below ``pose.min_silhouette_iou`` both ways round, so the poses command leaves it out."""
    from reconstruct.poses.config import PoseConfig
    cams, masks = _scene(foot_model, n=8)
    wrong = list(masks)
    wrong[3] = np.roll(masks[3], masks[3].shape[0] // 3, axis=0)  # the foot's outline a third of the frame lower
    _, report, _ = check_turns(cams, wrong, A4, margin=0.1, min_hull_iou=0.6)
    r = report[cams[3].name]
    assert max(r["iou"], r["iou_turned"]) < PoseConfig.min_silhouette_iou
    assert min(max(v["iou"], v["iou_turned"]) for n, v in report.items() if n != cams[3].name) > 0.6


def test_masks_that_carve_no_foot_turn_nothing(foot_model):
    """Masks that disagree with each other (each shifted its own way, as spilled or missed
    masks do) fit the hull of the others badly as posed: the check says it cannot judge and
    turns nothing, not even a camera that is turned."""
    cams, masks = _scene(foot_model)
    rng = np.random.default_rng(0)
    shifted = [np.roll(m, tuple(rng.integers(-40, 40, 2)), axis=(0, 1)) for m in masks]
    wrong = list(cams)
    wrong[2] = turned(cams[2])
    got, report, judged = check_turns(wrong, shifted, A4, margin=0.1, min_hull_iou=0.6)
    assert not judged and not any(r["turned"] for r in report.values())
    assert np.allclose(got[2].R, wrong[2].R)


def _quarter(camera):
    """The camera that sees the scene turned a quarter about the sheet's Z axis."""
    from dataclasses import replace
    return replace(camera, R=camera.R @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))


def test_the_quarter_turn_a_photo_is_posed_at_comes_from_the_hull_of_the_others(foot_model):
    """A photo whose two quarter turns the sheet and the cue could not tell: the hull of the
    other photos fits its mask the right way by far more than the margin, whichever way is
    listed first; a mask that is no foot (moved a third of the frame) is left out; with fewer
    than three posed photos nothing is carved and nothing chosen."""
    cams, masks = _scene(foot_model, n=8)
    by_name = {c.name: m for c, m in zip(cams, masks)}
    undecided = {cams[2].name: [cams[2], _quarter(cams[2])], cams[5].name: [_quarter(cams[5]), cams[5]]}
    others = [c for k, c in enumerate(cams) if k not in (2, 5)]
    chosen, report = choose_quarters(undecided, others, by_name, A4, margin=0.1, min_iou=0.4)
    assert [report[cams[2].name]["chosen"], report[cams[5].name]["chosen"]] == [0, 1]
    assert {c.name: np.allclose(c.R, cams[int(c.name)].R) for c in chosen} == {cams[2].name: True, cams[5].name: True}
    assert all(max(r["iou"]) - min(r["iou"]) > 0.2 for r in report.values()), report
    by_name[cams[2].name] = np.roll(masks[2], masks[2].shape[0] // 3, axis=0)
    chosen, report = choose_quarters(undecided, others, by_name, A4, margin=0.1, min_iou=0.4)
    assert report[cams[2].name]["chosen"] is None and [c.name for c in chosen] == [cams[5].name]
    assert choose_quarters(undecided, others[:2], by_name, A4, 0.1, 0.4) == ([], {})
