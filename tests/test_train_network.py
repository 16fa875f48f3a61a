"""Network: shapes, output ranges, bad input, and overfitting one small batch."""
from __future__ import annotations

import pytest
import torch

from test_train_helpers import make_shards
from train.config import AugConfig, LossConfig, ModelConfig
from train.data import StreamSpec, ValStream
from train.losses import angle_between, total_loss
from train.network import FootNet


@pytest.mark.parametrize("widths,norm,hw", [((8, 16, 32), "batch", (64, 48)),
                                             ((8, 12, 16, 24, 32), "group", (64, 96))])
def test_output_shapes_and_ranges(widths, norm, hw):
    torch.manual_seed(0)
    net = FootNet(ModelConfig(widths=widths, norm=norm)).eval()
    with torch.no_grad():
        out = net(torch.rand(2, 3, *hw))
    chans = {"mask_logit": 1, "toc": 3, "toc_logvar": 3, "normal": 3, "kappa": 1}
    for k, c in chans.items():
        assert out[k].shape == (2, c) + hw and out[k].dtype == torch.float32
    assert (out["toc"] >= 0).all() and (out["toc"] <= 1).all()
    torch.testing.assert_close(out["normal"].norm(dim=1), torch.ones(2, *hw))
    assert (out["kappa"] >= 0.01).all()
    assert (out["toc_logvar"] >= -16).all() and (out["toc_logvar"] <= 4).all()


def test_bad_input_is_refused():
    net = FootNet(ModelConfig(widths=(8, 16, 32)))
    with pytest.raises(ValueError, match="multiple of 8"):
        net(torch.rand(1, 3, 60, 48))
    with pytest.raises(ValueError, match="B, 3, H, W"):
        net(torch.rand(3, 64, 48))
    with pytest.raises(ValueError, match="norm"):
        FootNet(ModelConfig(norm="layer"))


def test_overfits_one_small_batch(tmp_path):
    urls = make_shards(tmp_path, n_per_scan=1)
    batch = next(iter(ValStream(StreamSpec(tuple(urls), (64, 48), AugConfig(), 2, 0), 2)))
    torch.manual_seed(0)
    net = FootNet(ModelConfig(widths=(8, 16, 32)))
    steps = 300
    opt = torch.optim.Adam(net.parameters(), 1e-2)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1 - 0.9 * s / steps)
    v = batch["valid"]

    def errors(out):
        bce = torch.nn.functional.binary_cross_entropy_with_logits(out["mask_logit"], batch["mask"])
        sq = ((out["toc"] - batch["toc"]) ** 2).sum(1, keepdim=True)[v].mean()
        ang = angle_between(out["normal"], batch["normal"])[v].mean()
        return torch.stack([bce, sq, ang]).detach()

    with torch.no_grad():
        first = errors(net(batch["image"]))
    for _ in range(steps):
        loss, _ = total_loss(net(batch["image"]), batch, LossConfig(mask=3.0, normal=1.0))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    with torch.no_grad():
        last = errors(net(batch["image"]))
    assert (last <= 0.1 * first).all(), (first, last)  # mask BCE, TOC sq. error, normal angle
