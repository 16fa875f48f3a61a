"""benchmarks.train_quality's view direction and its 'read the wrong way round' test."""
import pytest
import torch

from benchmarks.train_quality import reads_turned, view_direction


@pytest.mark.parametrize("azimuth, direction", [(0.0, "front"), (44.0, "front"), (-44.0, "front"),
                                                (90.0, "side"), (-120.0, "side"), (180.0, "behind"),
                                                (-170.0, "behind"), (530.0, "behind"), (136.0, "behind")])
def test_view_direction_from_the_camera_azimuth(azimuth, direction):
    assert view_direction({"camera": {"azimuth_deg": azimuth}}) == direction


def test_view_direction_is_none_without_an_azimuth():
    assert view_direction({"camera": {}}) is None and view_direction({}) is None


def _maps(true_x: torch.Tensor, pred_x: torch.Tensor, valid: torch.Tensor):
    toc = torch.zeros(1, 3, *true_x.shape)
    pred = toc.clone()
    toc[0, 0], pred[0, 0] = true_x, pred_x
    return {"toc": pred}, {"toc": toc, "valid": valid[None, None]}


def test_reads_turned_when_the_predicted_x_runs_against_the_true_one():
    x = torch.linspace(0, 1, 20)[None].expand(10, 20)
    valid = torch.ones(10, 20, dtype=torch.bool)
    out, lab = _maps(x, 0.2 + 0.5 * x, valid)  # squeezed but the right way round
    assert reads_turned(out, lab) is False
    out, lab = _maps(x, 1.0 - x, valid)  # heel read as toes
    assert reads_turned(out, lab) is True


def test_reads_turned_is_none_on_too_few_pixels():
    x = torch.linspace(0, 1, 20)[None].expand(10, 20)
    valid = torch.zeros(10, 20, dtype=torch.bool)
    valid[0, :10] = True
    out, lab = _maps(x, 1.0 - x, valid)
    assert reads_turned(out, lab, min_pixels=50) is None
    assert reads_turned(out, lab, min_pixels=5) is True
