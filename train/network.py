"""The predictor: a plain-PyTorch UNet with mask, TOC (mean, log-variance) and normal heads.

Input: display-sRGB images (B, 3, H, W) in [0, 1], H and W multiples of ``2^len(widths)``.
Outputs (all (B, C, H, W), float32 under autocast too):
``mask_logit`` (1), ``toc`` (3) mean in ``ModelConfig.toc_range`` (a sigmoid scaled to it;
the labels lie in [0, 1] and predict clamps to it), ``toc_logvar`` (3) per-axis log
sigma^2 in TOC units, ``normal`` (3) unit vectors in the OpenCV camera frame, ``kappa`` (1)
the angular-vMF concentration (Bae et al. 2021: elu + 1 + kappa_min) and, with
``ModelConfig.side_head``, ``side_logit`` (1) the per-pixel logit that the foot is a left
foot (footedness; predict pools it over the mask), with ``side_global`` plus an image-wide
term from the bottleneck; with ``ModelConfig.paper_head``, ``paper_logit`` (1) the logit that
the pixel is the sheet of paper under the foot.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from train.config import ModelConfig
from train.ops import unit

HEAD_CHANNELS = {"mask_logit": 1, "toc": 3, "toc_logvar": 3, "normal": 3, "kappa": 1}
#: the optional footedness head (ModelConfig.side_head)
SIDE_CHANNELS = {"side_logit": 1}
#: the optional sheet-of-paper head (ModelConfig.paper_head)
PAPER_CHANNELS = {"paper_logit": 1}


def head_channels(cfg: ModelConfig) -> dict[str, int]:
    """Output name -> channels of the 1x1 head, in order (the optional heads last, in the
    order they were added, so an older checkpoint's head fills the first rows)."""
    return {**HEAD_CHANNELS, **(SIDE_CHANNELS if cfg.side_head else {}),
            **(PAPER_CHANNELS if cfg.paper_head else {})}
_MEAN, _STD = 0.45, 0.25  # input normalisation of display-sRGB values


def _norm(cfg: ModelConfig, c: int) -> nn.Module:
    if cfg.norm == "batch":
        return nn.BatchNorm2d(c)
    if cfg.norm == "group":
        return nn.GroupNorm(max(1, c // 8), c)
    raise ValueError(f"model.norm must be 'batch' or 'group', got {cfg.norm!r}")


def conv_bn(cfg: ModelConfig, cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """3x3 conv (no bias) + norm + ReLU."""
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), _norm(cfg, cout),
                         nn.ReLU(inplace=True))


class ResBlock(nn.Module):
    """Two 3x3 conv-norm layers with an identity shortcut (same width)."""

    def __init__(self, cfg: ModelConfig, c: int):
        super().__init__()
        self.body = nn.Sequential(conv_bn(cfg, c, c), nn.Conv2d(c, c, 3, 1, 1, bias=False),
                                  _norm(cfg, c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.body(x))


class Up(nn.Module):
    """x2 bilinear upsampling, concatenation with the skip, one conv-norm-ReLU."""

    def __init__(self, cfg: ModelConfig, cin: int, cskip: int, cout: int):
        super().__init__()
        self.conv = conv_bn(cfg, cin + cskip, cout)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.conv(torch.cat([x, skip], 1))


class FootNet(nn.Module):
    """UNet: stride-2 encoder stages of ``cfg.widths``, a mirrored decoder to 1/2 resolution,
    a 1x1 head there, and x2 bilinear upsampling of the raw head maps (before activation)."""

    def __init__(self, cfg: ModelConfig = ModelConfig()):
        super().__init__()
        if len(cfg.widths) < 2:
            raise ValueError(f"model.widths needs >= 2 stages, got {cfg.widths}")
        self.cfg = cfg
        w = cfg.widths
        stages = []
        for i, c in enumerate(w):
            cin = 3 if i == 0 else w[i - 1]
            layers = [conv_bn(cfg, cin, c, stride=2)] + [ResBlock(cfg, c) for _ in range(cfg.blocks)]
            stages.append(nn.Sequential(*layers))
        self.encoder = nn.ModuleList(stages)
        self.decoder = nn.ModuleList(Up(cfg, w[i + 1], w[i], w[i]) for i in reversed(range(len(w) - 1)))
        self.channels = head_channels(cfg)
        self.head = nn.Conv2d(w[0], sum(self.channels.values()), 1)
        if cfg.side_head and cfg.side_global:
            self.side_global = nn.Linear(2 * w[-1], 1)
            nn.init.zeros_(self.side_global.weight)
            nn.init.zeros_(self.side_global.bias)

    @property
    def multiple(self) -> int:
        """Input height and width must be multiples of this."""
        return 2 ** len(self.cfg.widths)

    def forward(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        """image (B, 3, H, W) in [0, 1] -> dict of head maps (see module doc)."""
        if image.ndim != 4 or image.shape[1] != 3:
            raise ValueError(f"image must be (B, 3, H, W), got {tuple(image.shape)}")
        m = self.multiple
        if image.shape[-2] % m or image.shape[-1] % m:
            raise ValueError(f"image size {tuple(image.shape[-2:])} must be a multiple of {m}")
        x = (image - _MEAN) / _STD
        skips = []
        h = x
        for stage in self.encoder:
            h = stage(h)
            skips.append(h)
        h = skips[-1]
        for up, skip in zip(self.decoder, reversed(skips[:-1])):
            h = up(h, skip)
        raw = F.interpolate(self.head(h), size=x.shape[-2:], mode="bilinear", align_corners=False)
        out = self.split_heads(raw.float())
        if hasattr(self, "side_global"):
            out["side_logit"] = out["side_logit"] + self.global_side(skips[-1])[:, :, None, None]
        return out

    def global_side(self, bottleneck: torch.Tensor) -> torch.Tensor:
        """(B, C, h, w) bottleneck features -> (B, 1) image-wide footedness logit."""
        pooled = torch.cat([bottleneck.mean((2, 3)), bottleneck.amax((2, 3))], 1)
        return self.side_global(pooled.float())

    def split_heads(self, raw: torch.Tensor) -> dict[str, torch.Tensor]:
        """Raw head channels (B, 11 to 13, H, W) -> activated outputs (the logits raw)."""
        parts = dict(zip(self.channels, torch.split(raw, list(self.channels.values()), 1)))
        side = {k: parts[k] for k in ("side_logit", "paper_logit") if k in parts}
        return {**side,
            "mask_logit": parts["mask_logit"],
            "toc": self.cfg.toc_range[0] + (self.cfg.toc_range[1] - self.cfg.toc_range[0]) * torch.sigmoid(parts["toc"]),
            "toc_logvar": parts["toc_logvar"].clamp(self.cfg.logvar_min, self.cfg.logvar_max),
            "normal": unit(parts["normal"], dim=1),
            "kappa": F.elu(parts["kappa"]) + 1.0 + self.cfg.kappa_min,
        }


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
