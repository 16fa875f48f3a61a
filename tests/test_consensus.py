"""reconstruct.poses.consensus: cameras posed from a plain sheet vote, pair by pair, on where
the foot stands; a camera from a wrong sighting of the sheet is outvoted."""
from dataclasses import replace

import numpy as np
import pytest

from foot.geometry.camera import Camera
from reconstruct.poses.config import AgreeConfig, PoseConfig
from reconstruct.poses.consensus import camera_votes, in_box
from tests.helpers.synthetic import label_views, ring_cameras

A4 = (0.297, 0.210)


def _views(foot_model, n=8):
    """Exact label views of a right FIND foot centred on the sheet, from ``n`` ring cameras."""
    verts, faces = foot_model.posed(side="right", level=1)
    lo, hi = verts.min(0), verts.max(0)
    verts = verts - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    cams = ring_cameras(n, target=(0.0, 0.0, 0.03), radius=0.5, elevations=(30.0, 55.0), f=300.0,
                        width=240, height=320)
    return label_views(verts, faces, foot_model.surface_toc(level=1), cams)


def _off(cam: Camera, deg: float, shift=(0.0, 0.0, 0.0)) -> Camera:
    """The camera of a wrong sighting: the world turned ``deg`` about the sheet's Y axis
    and shifted (metres) before it (a shift up or down: a piece of the sheet taken for it)."""
    a = np.deg2rad(deg)
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return replace(cam, R=cam.R @ Ry, t=cam.t - cam.R @ Ry @ np.asarray(shift))


def test_the_box_over_the_sheet():
    X = np.array([[0.0, 0.0, 0.05], [0.29, 0.0, 0.05], [0.0, 0.0, -0.05], [0.0, 0.0, 0.4], [-0.2, 0.2, 0.0]])
    np.testing.assert_array_equal(in_box(X, A4, margin_m=0.15, top_m=0.3), [True, True, False, False, True])


def test_right_cameras_agree_and_wrong_ones_are_outvoted(foot_model):
    views = _views(foot_model)
    cams = [v.camera for v in views]
    cfg, match = AgreeConfig(), PoseConfig().match
    votes = camera_votes(cams, views, A4, cfg, match, np.random.default_rng(0))
    assert all(v["kept"] for v in votes.values()), votes
    wrong = list(cams)
    wrong[1], wrong[4] = _off(cams[1], 0.0, shift=(0.0, 0.0, 0.4)), _off(cams[4], 0.0, shift=(0.0, 0.0, -0.2))
    votes = camera_votes(wrong, views, A4, cfg, match, np.random.default_rng(0))
    assert votes["0001"]["kept"] is False and votes["0004"]["kept"] is False, votes
    assert all(votes[c.name]["kept"] for c in wrong if c.name not in ("0001", "0004")), votes
    assert "0001" in votes["0000"]["disagree"] and "0000" in votes["0002"]["agree"]


def test_a_camera_that_shares_no_matches_gets_no_vote(foot_model):
    views = _views(foot_model)
    cams = [v.camera for v in views]
    votes = camera_votes(cams, views, A4, AgreeConfig(min_shared=10 ** 6), PoseConfig().match,
                         np.random.default_rng(0))
    assert all(v["kept"] is None and not v["agree"] and not v["disagree"] for v in votes.values())


@pytest.mark.parametrize("field,value", [("agree_share", 1.01), ("max_px", 0.0), ("top_m", 0.01)])
def test_an_impossible_agreement_outvotes_every_camera(foot_model, field, value):
    views = _views(foot_model, n=6)
    votes = camera_votes([v.camera for v in views], views, A4, AgreeConfig(**{field: value}),
                         PoseConfig().match, np.random.default_rng(0))
    assert not any(v["kept"] for v in votes.values())


def test_a_camera_no_pair_voted_on_stays_only_where_the_silhouettes_can_judge():
    from reconstruct.poses.reference import unvoted_kept
    fits, misfits = {"iou": 0.65, "iou_turned": 0.3}, {"iou": 0.2, "iou_turned": 0.35}
    assert unvoted_kept(fits, True, 0.4) and unvoted_kept({"iou": 0.1, "iou_turned": 0.45}, True, 0.4)
    assert not unvoted_kept(fits, False, 0.4)  # the hull fits the masks too poorly to judge by
    assert not unvoted_kept(misfits, True, 0.4) and not unvoted_kept(None, True, 0.4)
