"""reconstruct.poses.sheet_fit: cameras from the edges of a plain sheet, three or four sides a
photo, fitted jointly with one focal length; checked against the true cameras."""
from pathlib import Path

import numpy as np
import pytest

from foot.board import PAPER
from foot.geometry.camera import Camera, intrinsics
from reconstruct.poses.scale import BoardError
from reconstruct.poses.sheet import SheetSighting
from reconstruct.poses.sheet_fit import FootCue, _start_focal, sheet_cameras
from tests.helpers.synthetic import ring_cameras, rotation_deg

A4 = PAPER["a4"]
HEEL_TOE = np.array([[-0.11, 0.0, 0.03], [0.11, 0.0, 0.01]])


def sighting(cam, rng, hide: int | None = None, shift: int = 0, noise_px: float = 0.2,
             off_px: dict | None = None, sheet=A4) -> SheetSighting:
    """What a detector would report: 60 noisy points on each side (corner i -> i + 1), the
    side ``hide`` missing and its corners 15 px astray, sides ``off_px`` {side: pixels}
    moved sideways (a misdetection), all in an arbitrary cyclic order (``shift``)."""
    corners = cam.project(sheet.corners()[0])[0]
    quad = corners + rng.normal(0, 0.3, corners.shape)
    edges = []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-d[1], d[0]])
        s = np.linspace(0.15, 0.85, 60)[:, None]
        pts = a + s * (b - a) + rng.normal(0, noise_px, (60, 1)) * normal
        edges.append(pts + (off_px or {}).get(i, 0.0) * normal)
    if hide is not None:
        edges[hide] = None
        quad[hide] += rng.normal(0, 15, 2)
        quad[(hide + 1) % 4] += rng.normal(0, 15, 2)
    return SheetSighting(np.roll(quad, -shift, axis=0), tuple(edges[shift:] + edges[:shift]))


def cameras_and_inputs(rng, n=8, sheet=A4):
    cams = ring_cameras(n, target=(0.0, 0.0, 0.04), radius=0.5, elevations=(25.0, 45.0, 70.0), f=520.0)
    hidden = {1: 2, 4: 0, 6: 3}  # a 26 cm foot hides one side in several photos
    sights = [sighting(c, rng, hide=hidden.get(k), shift=k % 4, sheet=sheet) for k, c in enumerate(cams)]
    headings = [FootCue(tuple(c.project(HEEL_TOE)[0]), 0.5) for c in cams]
    sizes = [(c.name, c.width, c.height) for c in cams]
    return cams, sizes, sights, headings


@pytest.mark.parametrize("paper", ["a4", "letter"])
def test_cameras_from_three_or_four_sides_a_photo(paper):
    """Four-sided photos within 0.1 deg / 1.5 mm, three-sided ones within the issue's
    1 deg / 5 mm or left out: three sides seen nearly head-on pin a camera down poorly
    (0.2 px of edge noise moves it by up to 8 mm), and the fit's own uncertainty says so
    (here held to 2 mm; the default 5 mm keeps more photos, which a reconstruction needs more
    than their last millimetres)."""
    rng = np.random.default_rng(0)
    cams, sizes, sights, headings = cameras_and_inputs(rng, sheet=PAPER[paper])
    # focal prior 15 % off; views pinned down worse than 2 mm (one sigma) left out
    got = sheet_cameras(sizes, sights, headings, PAPER[paper], [600.0] * len(cams), max_std_mm=2.0)
    three = {c.name for c, s in zip(cams, sights) if s.seen == 3}
    assert set(got.unposed) <= three and len(got.cameras) >= 6
    truth = {c.name: c for c in cams}
    for g in got.cameras:  # the sheet frame is the world frame here
        c = truth[g.name]
        assert abs(g.K[0, 0] / 520.0 - 1) < 0.003
        rot, centre = (1.0, 0.005) if g.name in three else (0.1, 0.0015)
        assert rotation_deg(g.R, c.R) < rot, g.name
        assert np.linalg.norm(g.center - c.center) < centre, g.name
    assert got.rms_px < 0.3
    loose = {g.name: g for g in sheet_cameras(sizes, sights, headings, PAPER[paper], [600.0] * len(cams),
                                             max_std_mm=1e9).cameras}
    assert sorted(loose) == sorted(truth)  # with no limit on the uncertainty every photo is posed
    if got.unposed:
        worst = max(np.linalg.norm(loose[n].center - truth[n].center) for n in got.unposed)
        kept = max(np.linalg.norm(g.center - truth[g.name].center) for g in got.cameras)
        assert worst > kept  # and the ones left out are the ones it poses worst


def test_a_misdetected_side_is_dropped_not_fitted():
    """One photo's side found 25 px off (the foot's sole taken for an edge): the photo is
    still posed from its other three sides, as well as three sides allow (fitting the bad
    side would move it by degrees)."""
    rng = np.random.default_rng(1)
    cams, sizes, sights, headings = cameras_and_inputs(rng)
    sights[3] = sighting(cams[3], rng, off_px={1: 25.0})
    got = {c.name: c for c in sheet_cameras(sizes, sights, headings, A4, [520.0] * len(cams)).cameras}
    assert rotation_deg(got[cams[3].name].R, cams[3].R) < 0.6
    assert np.linalg.norm(got[cams[3].name].center - cams[3].center) < 0.008


def _false_side(s: SheetSighting, side: int, off_px: tuple[float, float]) -> SheetSighting:
    """``s`` with side ``side``'s points moved sideways by off_px[0] at its start growing to
    off_px[1] at its end (another outline, the foot's or the leg's, taken for it)."""
    e = list(s.edges)
    d = (e[side][-1] - e[side][0]) / np.linalg.norm(e[side][-1] - e[side][0])
    e[side] = e[side] + np.linspace(*off_px, len(e[side]))[:, None] * np.array([-d[1], d[0]])
    return SheetSighting(s.quad, tuple(e))


@pytest.mark.parametrize("view, side, off_px", [(0, 3, (20.0, 20.0)), (3, 2, (10.0, 25.0))])
def test_four_sides_that_make_no_rectangle_lose_the_false_one_or_the_photo(view, side, off_px):
    """A four-sided photo with one side 10-25 px off (photos_unseen s7023: the foot's outline
    taken for the far side): fitting all four, the fit spreads the error over the true sides
    and the camera ends 5-6 deg off (the code before the rule kept it so). Now the false side
    is dropped where it stands out, or the photo is left out; either way no camera is kept
    more than 0.6 deg off, and the other four-sided photos stay posed."""
    rng = np.random.default_rng(1)
    cams, sizes, sights, headings = cameras_and_inputs(rng)
    sights[view] = _false_side(sights[view], side, off_px)
    got = {c.name: c for c in sheet_cameras(sizes, sights, headings, A4, [520.0] * len(cams)).cameras}
    for k, c in enumerate(cams):
        if c.name in got:
            assert rotation_deg(got[c.name].R, c.R) < 0.6, c.name
        else:  # the photo with the false side, or a three-sided one the fit pins down poorly
            assert k == view or sights[k].seen == 3, c.name
    assert all(c.name in got for k, c in enumerate(cams) if k != view and sights[k].seen == 4)


def test_photos_without_the_foot_or_three_sides_are_left_out():
    rng = np.random.default_rng(2)
    cams, sizes, sights, headings = cameras_and_inputs(rng)
    sights[2] = SheetSighting(sights[2].quad, (None, None) + sights[2].edges[2:])
    headings[5] = None
    sights[7] = None
    got = sheet_cameras(sizes, sights, headings, A4, [520.0] * len(cams), max_std_mm=1e9)
    assert got.unposed == [cams[k].name for k in (2, 5, 7)]


def test_too_few_photos_is_a_clear_error():
    rng = np.random.default_rng(3)
    cams, sizes, sights, headings = cameras_and_inputs(rng, n=3)
    with pytest.raises(BoardError, match="only 1 photos show three or more of its sides"):
        sheet_cameras(sizes, [sights[0], None, None], headings, A4, [520.0] * 3)


def test_a_photo_from_behind_is_turned_by_the_heel_it_sees():
    """Photo 4 stands at the heel's end (-X) and sees no toes: the mean TOC x it sees (the
    heel, near 0) turns the sheet; the toes' cue (near 1) would turn it by 180 deg."""
    rng = np.random.default_rng(4)
    cams, sizes, sights, headings = cameras_and_inputs(rng)
    for mean_x, want in ((0.1, 0.0), (0.9, 180.0)):
        headings[4] = FootCue(None, mean_x)
        got = {c.name: c for c in sheet_cameras(sizes, sights, headings, A4, [520.0] * len(cams),
                                                max_std_mm=1e9).cameras}  # it shows three sides only
        assert abs(rotation_deg(got[cams[4].name].R, cams[4].R) - want) < 0.6


def test_a_side_photo_whose_cue_cannot_tell_quarter_turns_is_left_out():
    """Photo 6 stands at the foot's side (-Y), shows three sides, and knows only the mean
    TOC x it sees: that cue favours no turn of the sheet, so it is left out rather than
    turned by a quarter (long sides taken for short); with both ends of the foot it is posed."""
    rng = np.random.default_rng(5)
    cams, sizes, sights, headings = cameras_and_inputs(rng, sheet=PAPER["letter"])
    side = headings[6]
    headings[6] = FootCue(None, 0.66)
    got = sheet_cameras(sizes, sights, headings, PAPER["letter"], [520.0] * len(cams), max_std_mm=1e9)
    assert cams[6].name in got.unposed
    assert all(rotation_deg(c.R, cams[int(c.name)].R) < 0.6 for c in got.cameras)
    ways = got.undecided[cams[6].name]  # every turn the cue cannot rule out, for the silhouettes
    turns = sorted(rotation_deg(c.R, cams[6].R) for c in ways)
    assert set(got.undecided) == {cams[6].name} and len(ways) >= 3, turns  # the cue tells no half turn either
    assert turns[0] < 0.6 and min(turns[1:]) > 85 and max(turns) > 170, turns
    headings[6] = side
    got = sheet_cameras(sizes, sights, headings, PAPER["letter"], [520.0] * len(cams), max_std_mm=1e9)
    assert cams[6].name not in got.unposed


def test_heel_and_toe_from_the_way_toc_x_grows_when_the_heel_is_hidden():
    """No pixel with TOC x < 0.3 (the heel behind the leg): the two points lie along the
    image direction in which TOC x grows; a mask without such a trend gives None."""
    from reconstruct.poses.reference import heel_and_toe
    from reconstruct.views import View

    h, w = 60, 80
    v, u = np.mgrid[0:h, 0:w] + 0.5
    mask = (np.abs(u - 40) < 30) & (np.abs(v - 30) < 10)
    toc = np.zeros((h, w, 3))
    toc[..., 0] = 0.35 + 0.6 * (70 - u) / 60  # grows to the left: toes on the left
    cam = Camera(K=intrinsics(80.0, w, h), R=np.eye(3), t=np.zeros(3), width=w, height=h, name="0000")
    heel, toe = heel_and_toe(View(cam, mask, toc, np.zeros((h, w, 3))))
    d = (toe - heel) / np.linalg.norm(toe - heel)
    assert d @ [-1.0, 0.0] > 0.99 and np.all(mask[int(heel[1]), int(heel[0])])
    toc[..., 0] = 0.5 + 0.1 * rng_noise(h, w)
    assert heel_and_toe(View(cam, mask, toc, np.zeros((h, w, 3)))) is None


def rng_noise(h, w):
    return np.random.default_rng(0).uniform(-1, 1, (h, w))


def test_cameras_that_make_no_foot_size_are_refused():
    """The board's metric frame gives the foot its size: a mean-foot scale that puts it at
    metres (photos_unseen s7006's wrong sheets: 0.115) is a PoseError naming the length."""
    from foot.model.numpy_model import default_model
    from reconstruct.poses.config import PoseConfig
    from reconstruct.poses.reference import check_foot_length
    from reconstruct.poses.toc_poses import PoseError

    model, bounds = default_model(), PoseConfig().foot_length_m
    assert 0.25 < check_foot_length(model, 1.0, bounds, "a4", []) < 0.29
    assert check_foot_length(model, 0.97, bounds, "a4", []) > check_foot_length(model, 1.0, bounds, "a4", [])
    with pytest.raises(PoseError, match=r"foot 2\d\d\d mm long.*letter was found wrong.*'0001'"):
        check_foot_length(model, 0.115, bounds, "letter", ["0001"])
    with pytest.raises(PoseError, match="pose.foot_length_m"):
        check_foot_length(model, 3.0, bounds, "a4", [])


def _recorded(path: Path) -> tuple[list, list, list]:
    """Sizes, sightings and foot cues saved from a scene's sheet search (keys ``K_quad``,
    ``K_edgeI``, ``K_ends``, ``K_mean_x`` per view K)."""
    d = np.load(path)
    w, h = (int(x) for x in d["size"])
    sizes, sights, cues = [], [], []
    for k, name in enumerate(d["names"]):
        sizes.append((str(name), w, h))
        edges = tuple(d[f"{k}_edge{i}"].astype(float) if f"{k}_edge{i}" in d else None for i in range(4))
        sights.append(SheetSighting(d[f"{k}_quad"], edges) if f"{k}_quad" in d else None)
        ends = tuple(d[f"{k}_ends"]) if f"{k}_ends" in d else None
        cues.append(FootCue(ends, float(d[f"{k}_mean_x"])) if f"{k}_mean_x" in d else None)
    return sizes, sights, cues


def test_a_start_focal_the_vanishing_points_get_wrong_is_retried_from_the_prior():
    """photos_unseen s7030 (photo_v17's predictions; true focal length 500 px): its three
    four-sided photos look along the sheet, so their vanishing points say 240-420 px and the
    fit from there poses one photo; from the prior (512 px) it poses four, at 497.5 px."""
    sizes, sights, cues = _recorded(Path(__file__).parent / "data" / "sheet_s7030.npz")
    assert _start_focal([s for s in sights if s is not None], 480, 640, 512.0) < 350  # the premise
    got = sheet_cameras(sizes, sights, cues, A4, [512.0] * len(sizes))
    assert len(got.cameras) >= 4 and got.rms_px < 1.0
    assert all(abs(c.K[0, 0] / 500.0 - 1) < 0.01 for c in got.cameras)


def test_corners_that_disagree_with_the_edges_do_not_break_the_fit():
    """Four-sided photos whose corners are those of a 260 px lens (their edges a 520 px one):
    the vanishing points start the fit at 260 px, some IPPE starts come out NaN, and the
    cameras still come from the edges at 520 px."""
    rng = np.random.default_rng(2)
    cams, sizes, sights, headings = cameras_and_inputs(rng)
    for k, (c, s) in enumerate(zip(cams, sights)):
        if s.seen == 4:
            wide = Camera(K=intrinsics(260.0, c.width, c.height), R=c.R, t=c.t, width=c.width, height=c.height)
            sights[k] = SheetSighting(np.roll(wide.project(A4.corners()[0])[0], -(k % 4), axis=0), s.edges)
    got = sheet_cameras(sizes, sights, headings, A4, [600.0] * len(cams))
    assert len(got.cameras) >= 5 and all(abs(c.K[0, 0] / 520.0 - 1) < 0.003 for c in got.cameras)
