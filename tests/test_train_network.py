"""Network: shapes, output ranges, bad input, and overfitting one small batch."""
from __future__ import annotations

import pytest
import torch

from tests.helpers.shards import make_shards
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
    lo, hi = ModelConfig().toc_range
    assert (out["toc"] >= lo).all() and (out["toc"] <= hi).all()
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


def test_footedness_head_and_checkpoints_without_it():
    """The side head adds one channel; a checkpoint written before it existed loads without
    it, and grows into a network with it (its 11 channels kept, the new one fresh)."""
    import torch
    from train.checkpoint import load_weights, model_config_of
    from train.config import ModelConfig
    from train.network import FootNet
    old = FootNet(ModelConfig(widths=(8, 16), side_head=False, paper_head=False))
    new = FootNet(ModelConfig(widths=(8, 16), paper_head=False))
    assert new.head.out_channels == old.head.out_channels + 1
    out = new(torch.rand(2, 3, 32, 32))
    assert out["side_logit"].shape == (2, 1, 32, 32) and "side_logit" not in old(torch.rand(1, 3, 32, 32))
    cfg = {k: v for k, v in ModelConfig(widths=(8, 16)).__dict__.items() if k != "side_head"}
    assert model_config_of({"model_config": cfg})["side_head"] is False  # written before the key
    fresh = new.head.weight[11:].detach().clone()
    load_weights(new, old.state_dict(), grow_head=True)
    assert torch.equal(new.head.weight[:11], old.head.weight) and torch.equal(new.head.weight[11:], fresh)
    with pytest.raises(RuntimeError):
        load_weights(new, old.state_dict())  # without grow_head the shapes must match


def test_paper_head_grows_from_a_checkpoint_without_it():
    """The paper head adds the last channel: a checkpoint with the footedness head but no
    paper head (photo_v5) grows into it, its 12 channels kept and the outputs they make equal,
    and the grown network's config records the head."""
    import torch
    from train.checkpoint import load_weights, model_config_of
    from train.config import ModelConfig
    from train.network import FootNet
    torch.manual_seed(0)
    old, new = FootNet(ModelConfig(widths=(8, 16), paper_head=False)).eval(), FootNet(ModelConfig(widths=(8, 16)))
    assert new.head.out_channels == old.head.out_channels + 1 == 13
    cfg = {k: v for k, v in ModelConfig(widths=(8, 16)).__dict__.items() if k != "paper_head"}
    assert model_config_of({"model_config": cfg})["paper_head"] is False  # written before the key
    load_weights(new, old.state_dict(), grow_head=True)
    new.eval()
    x = torch.rand(2, 3, 32, 32)
    a, b = old(x), new(x)
    assert all(torch.allclose(a[k], b[k]) for k in a) and "paper_logit" not in a
    assert b["paper_logit"].shape == (2, 1, 32, 32)


def test_global_footedness_term_grows_from_zero():
    """A checkpoint with the per-pixel side head only (``side_global`` False) grows into the
    network with the image-wide term, which starts at zero (the same outputs) and learns."""
    import torch
    from train.checkpoint import load_weights, model_config_of
    from train.config import ModelConfig
    from train.network import FootNet
    torch.manual_seed(0)
    old, new = FootNet(ModelConfig(widths=(8, 16), side_global=False)).eval(), FootNet(ModelConfig(widths=(8, 16)))
    assert not hasattr(old, "side_global") and new.side_global.in_features == 32
    cfg = {k: v for k, v in ModelConfig(widths=(8, 16)).__dict__.items() if k != "side_global"}
    assert model_config_of({"model_config": cfg})["side_global"] is False
    load_weights(new, old.state_dict(), grow_head=True)
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        assert torch.allclose(new.eval()(x)["side_logit"], old(x)["side_logit"])
    new.train()(x)["side_logit"].sum().backward()
    assert new.side_global.bias.grad is not None and float(new.side_global.bias.grad) != 0.0


def test_footedness_label_follows_mirrored_crops():
    import numpy as np
    import torch
    from train.augment import make_example
    from train.config import AugConfig
    from train.losses import side_bce
    rng = np.random.default_rng(0)
    maps = {"rgb": rng.random((40, 30, 3)).astype(np.float32), "mask": np.zeros((40, 30), np.float32),
            "toc": np.zeros((40, 30, 3), np.float32), "normal": np.zeros((40, 30, 3), np.float32)}
    maps["mask"][10:30, 8:22] = 1
    maps["normal"][..., 2] = -1
    seen = set()
    for i in range(30):
        for flip_p, side in ((0.0, "left"), (1.0, "left"), (1.0, "right")):
            ex = make_example(maps, (32, 24), AugConfig(flip_p=flip_p), np.random.default_rng(i), side=side)
            assert float(ex["left"]) == float((side == "left") != (flip_p == 1.0))
            seen.add(float(ex["left"]))
    assert seen == {0.0, 1.0}
    valid = torch.ones(2, 1, 4, 4, dtype=torch.bool)
    good = side_bce(torch.full((2, 1, 4, 4), 5.0) * torch.tensor([1, -1]).view(2, 1, 1, 1), torch.tensor([1.0, 0.0]), valid)
    bad = side_bce(torch.full((2, 1, 4, 4), 5.0) * torch.tensor([1, -1]).view(2, 1, 1, 1), torch.tensor([0.0, 1.0]), valid)
    assert float(good) < 0.01 < 4.0 < float(bad)


def test_toc_range_and_checkpoints_of_the_old_range():
    """The TOC spans ``model.toc_range``; a checkpoint written before the key is the range
    (0, 1) and gives the outputs it gave; retargeting its head to a wider range keeps the
    TOC within 0.02 where it is mid-range, and leaves every other output as it was."""
    from train.checkpoint import load_weights, model_config_of, retarget_toc
    torch.manual_seed(0)
    old = FootNet(ModelConfig(widths=(8, 16), toc_range=(0.0, 1.0))).eval()
    with torch.no_grad():  # raw TOC logits spread over +-3
        old.head.weight[1:4] *= 40.0
    cfg = {k: v for k, v in ModelConfig(widths=(8, 16)).__dict__.items() if k != "toc_range"}
    assert model_config_of({"model_config": cfg})["toc_range"] == (0.0, 1.0)  # written before the key
    new = FootNet(ModelConfig(widths=(8, 16))).eval()
    load_weights(new, retarget_toc(old.state_dict(), new.channels, (0.0, 1.0), new.cfg.toc_range))
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        a, b = old(x), new(x)
    mid = (a["toc"] > 0.3) & (a["toc"] < 0.7)
    assert mid.float().mean() > 0.2 and (a["toc"] < 0.1).any() and (a["toc"] > 0.9).any()
    assert (a["toc"] - b["toc"])[mid].abs().max() < 0.02
    assert ((b["toc"] - 0.5).abs() >= (a["toc"] - 0.5).abs() - 1e-6).all()  # the ends move out
    assert all(torch.equal(a[k], b[k]) for k in a if k != "toc")


@pytest.mark.parametrize("bad", [(0.0, 0.5), (0.6, 1.0), (1.0, 0.0)])
def test_a_toc_range_without_the_middle_is_refused(bad):
    from foot.config import from_dict
    with pytest.raises(ValueError, match="model.toc_range"):
        from_dict(ModelConfig, {"toc_range": bad})
