"""Image and label augmentation: linear RGB -> display sRGB, photometric and geometric jitter.

Pixel convention: continuous pixel coordinates with the centre of pixel (row i, col j) at
(j + 0.5, i + 0.5) (DESIGN.md). A geometric augmentation is one 2x3 affine matrix ``M`` that
maps source pixel coordinates to output pixel coordinates, ``q = A p + b``; it is the same for
the image and every label map. Its orthogonal part (in-plane rotation, optional mirror) is
applied to the camera-frame normals: an image rotation by theta is a camera roll about +Z, so
normal (x, y) rotate by theta; a horizontal flip negates normal x. TOC values never change.
Zoom/crop change only the intrinsics: ``K' = [[s f, 0, c'], [0, s f, c'], [0, 0, 1]]`` with
``s = sqrt|det A|`` and ``c' = A c + b``.

All randomness comes from a ``numpy.random.Generator`` passed in (seeded per sample).
"""
from __future__ import annotations

import io
import math

import numpy as np
import torch
import torch.nn.functional as F
from kornia.enhance import adjust_brightness, adjust_contrast, adjust_hue, adjust_saturation
from kornia.filters import gaussian_blur2d
from kornia.geometry.transform import warp_affine
from PIL import Image

from train.config import AugConfig
from train.ops import unit


def linear_to_srgb(x: torch.Tensor) -> torch.Tensor:
    """IEC 61966-2-1 sRGB transfer curve of linear values (clipped to [0, 1]); any shape."""
    x = x.clamp(0.0, 1.0)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.clamp_min(1e-12) ** (1 / 2.4) - 0.055)


def crop_matrix(in_hw: tuple[int, int], out_hw: tuple[int, int], zoom: float = 1.0,
                center: tuple[float, float] | None = None, theta: float = 0.0,
                flip: bool = False) -> np.ndarray:
    """2x3 affine (source pixels -> output pixels) of a rotated, zoomed, optionally mirrored crop.

    The crop has the output's aspect; at ``zoom=1`` it is the largest one that fits the source,
    centred on ``center`` ((x, y) source pixels; default: the image centre). ``theta`` radians,
    positive = counter-clockwise on screen (x right, y down), about the crop centre.
    """
    hi, wi = in_hw
    ho, wo = out_hw
    s = min(wi / wo, hi / ho)  # source pixels per output pixel of the zoom-1 crop
    scale = zoom / s
    cx, cy = center if center is not None else (wi / 2.0, hi / 2.0)
    c, si = math.cos(theta), math.sin(theta)
    rot = np.array([[c, si], [-si, c]])  # CCW on screen with y pointing down
    mirror = np.diag([-1.0, 1.0]) if flip else np.eye(2)
    a = scale * mirror @ rot
    b = np.array([wo / 2.0, ho / 2.0]) - a @ np.array([cx, cy])
    return np.concatenate([a, b[:, None]], axis=1)


def random_matrix(rng: np.random.Generator, in_hw: tuple[int, int], out_hw: tuple[int, int],
                  cfg: AugConfig) -> np.ndarray:
    """Random resized crop + in-plane rotation + horizontal flip, as :func:`crop_matrix`."""
    hi, wi = in_hw
    zoom = float(np.exp(rng.uniform(np.log(cfg.zoom[0]), np.log(cfg.zoom[1]))))
    s = min(wi / out_hw[1], hi / out_hw[0]) / zoom
    crop_w, crop_h = out_hw[1] * s, out_hw[0] * s
    cx = wi / 2.0 + rng.uniform(-1, 1) * (cfg.shift * crop_w + max(0.0, (wi - crop_w) / 2))
    cy = hi / 2.0 + rng.uniform(-1, 1) * (cfg.shift * crop_h + max(0.0, (hi - crop_h) / 2))
    theta = math.radians(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg))
    flip = bool(rng.random() < cfg.flip_p)
    return crop_matrix(in_hw, out_hw, zoom, (cx, cy), theta, flip)


def foot_box(mask: np.ndarray, threshold: float = 0.5) -> tuple[float, float, float, float] | None:
    """Bounding box ``(x0, y0, x1, y1)`` (pixel edges, source pixels) of ``mask >= threshold``
    for a mask (H, W); None when no pixel is set."""
    rows = np.flatnonzero((mask >= threshold).any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero((mask >= threshold).any(axis=0))
    return float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1)


def box_zoom(in_hw: tuple[int, int], out_hw: tuple[int, int], box: tuple[float, float, float, float],
             margin: float, max_scale: float = 3.0) -> tuple[float, tuple[float, float]]:
    """(zoom, centre) for :func:`crop_matrix` of the crop with the output's aspect that holds
    ``box`` (x0, y0, x1, y1) enlarged ``margin`` times, at most ``max_scale`` output pixels
    per source pixel."""
    hi, wi = in_hw
    ho, wo = out_hw
    bw, bh = max(box[2] - box[0], 1.0), max(box[3] - box[1], 1.0)
    scale = min(wo / (margin * bw), ho / (margin * bh), max_scale)
    zoom = scale * min(wi / wo, hi / ho)
    return zoom, ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0)


def foot_matrix(in_hw: tuple[int, int], out_hw: tuple[int, int], box: tuple[float, float, float, float],
                cfg: AugConfig, rng: np.random.Generator | None = None) -> np.ndarray:
    """Affine of a crop centred on the foot box: deterministic (margin the geometric mean of
    ``cfg.foot_margin``, no rotation) when ``rng`` is None, else jittered (margin, centre,
    rotation, flip) as documented in :class:`~train.config.AugConfig`."""
    lo, hi = cfg.foot_margin
    if rng is None:
        zoom, centre = box_zoom(in_hw, out_hw, box, math.sqrt(lo * hi), cfg.foot_max_scale)
        return crop_matrix(in_hw, out_hw, zoom, centre)
    margin = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
    zoom, (cx, cy) = box_zoom(in_hw, out_hw, box, margin, cfg.foot_max_scale)
    s = min(in_hw[1] / out_hw[1], in_hw[0] / out_hw[0]) / zoom  # source pixels per output pixel
    cx += rng.uniform(-1, 1) * cfg.foot_shift * out_hw[1] * s
    cy += rng.uniform(-1, 1) * cfg.foot_shift * out_hw[0] * s
    theta = math.radians(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg))
    flip = bool(rng.random() < cfg.flip_p)
    return crop_matrix(in_hw, out_hw, zoom, (cx, cy), theta, flip)


def example_matrix(mask: np.ndarray, out_hw: tuple[int, int], cfg: AugConfig,
                   rng: np.random.Generator | None, fg_threshold: float = 0.5) -> np.ndarray:
    """The sample's geometric affine: a foot crop (with ``cfg.foot_crop_p``; always without
    ``rng`` when it is > 0), else the random frame crop, else (no ``rng``) the identity crop."""
    hw = mask.shape[:2]
    jitter = rng is not None and cfg.enabled
    use_foot = cfg.enabled and cfg.foot_crop_p > 0 and (not jitter or rng.random() < cfg.foot_crop_p)
    box = foot_box(mask, fg_threshold) if use_foot else None
    if box is not None:
        return foot_matrix(hw, out_hw, box, cfg, rng if jitter else None)
    return random_matrix(rng, hw, out_hw, cfg) if jitter else crop_matrix(hw, out_hw)


def normal_rotation(m: np.ndarray) -> np.ndarray:
    """(2, 2) orthogonal part (rotation or mirror) of the affine's linear part, via the SVD."""
    u, _, vt = np.linalg.svd(m[:, :2])
    return u @ vt


def _warp(x: torch.Tensor, m: np.ndarray, out_hw: tuple[int, int], mode: str) -> torch.Tensor:
    """Warp (C, H, W) by the affine ``m`` (our pixel convention) with kornia; zeros outside."""
    a, b = m[:, :2], m[:, 2]
    bk = b + a @ np.array([0.5, 0.5]) - 0.5  # kornia puts pixel centres at integers
    mk = torch.from_numpy(np.concatenate([a, bk[:, None]], 1)).to(x.dtype)[None]
    return warp_affine(x[None], mk, out_hw, mode=mode, align_corners=True)[0]


def warp_labels(labels: dict[str, torch.Tensor], m: np.ndarray, out_hw: tuple[int, int],
                fg_threshold: float = 0.5) -> dict[str, torch.Tensor]:
    """Warp label maps identically to the image.

    labels: ``mask`` (1, H, W) coverage 0..1 (nearest), plus any of ``toc`` (3, H, W),
    ``normal`` (3, H, W), ``depth`` (1, H, W): these are foreground-only values, resampled
    bilinearly from foreground pixels only (no blending with the background), 0 elsewhere.
    Normals are rotated/mirrored by :func:`normal_rotation` and renormalised.
    Returns the same keys plus ``valid`` (1, H, W) bool: foot pixels with a label.
    """
    mask = labels["mask"]
    w = (mask >= fg_threshold).to(mask.dtype)
    out = {"mask": _warp(mask, m, out_hw, "nearest")}
    wsum = _warp(w, m, out_hw, "bilinear")
    valid = (wsum > 0.5) & (out["mask"] >= fg_threshold)
    out["valid"] = valid
    for key in ("toc", "normal", "depth"):
        if key not in labels:
            continue
        v = _warp(labels[key] * w, m, out_hw, "bilinear") / wsum.clamp_min(1e-6)
        if key == "normal":
            r = torch.from_numpy(normal_rotation(m)).to(v.dtype)
            v = torch.cat([torch.einsum("ij,jhw->ihw", r, v[:2]), v[2:]], 0)
            v = unit(v, dim=0)
        out[key] = torch.where(valid, v, torch.zeros_like(v))
    return out


def paper_label(paper: np.ndarray | None, m: np.ndarray,
                out_hw: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """The sheet-of-paper label (H, W) 0/1 warped like the mask (nearest) to (1, h, w), and
    ``has_paper`` () 1.0; zeros and 0.0 for a sample rendered without the label (None)."""
    if paper is None:
        return torch.zeros((1, *out_hw)), torch.tensor(0.0)
    label = torch.from_numpy(np.ascontiguousarray(paper, dtype=np.float32))[None]
    return _warp(label, m, out_hw, "nearest"), torch.tensor(1.0)


def white_balance(rgb: torch.Tensor, rng: np.random.Generator, amount: float) -> torch.Tensor:
    """Per-channel gains on a linear image (3, H, W) (a phone's white balance)."""
    w, u = rng.uniform(-amount, amount, 2)
    gains = torch.tensor([1.0 + w, 1.0 + 0.25 * amount * u, 1.0 - w], dtype=rgb.dtype)
    return rgb * gains[:, None, None]


def shadow(rgb: torch.Tensor, rng: np.random.Generator, strength: tuple[float, float]) -> torch.Tensor:
    """Darken a linear image (3, H, W) beyond a random line through it, with a soft edge
    (a cast shadow: the light's blocker is out of the frame)."""
    h, w = rgb.shape[-2:]
    ang = rng.uniform(0, 2 * math.pi)
    cy, cx = rng.uniform(0.2, 0.8) * h, rng.uniform(0.2, 0.8) * w
    yy, xx = torch.meshgrid(torch.arange(h, dtype=rgb.dtype), torch.arange(w, dtype=rgb.dtype), indexing="ij")
    d = (xx - cx) * math.cos(ang) + (yy - cy) * math.sin(ang)
    soft = max(1.0, rng.uniform(0.01, 0.08) * max(h, w))
    dark = float(rng.uniform(*strength))
    return rgb * (1.0 - dark * torch.sigmoid(d / soft))


def motion_blur(img: torch.Tensor, rng: np.random.Generator, length_px: tuple[float, float]) -> torch.Tensor:
    """Blur (1, 3, H, W) along a random direction over a random length (pixels)."""
    length = float(rng.uniform(*length_px))
    k = 2 * int(math.ceil(length / 2)) + 1
    ang = rng.uniform(0, math.pi)
    t = torch.linspace(-length / 2, length / 2, 4 * k)
    kernel = torch.zeros(k, k, dtype=img.dtype)
    xs = (t * math.cos(ang) + k // 2).round().long().clamp(0, k - 1)
    ys = (t * math.sin(ang) + k // 2).round().long().clamp(0, k - 1)
    kernel.index_put_((ys, xs), torch.ones_like(t, dtype=img.dtype), accumulate=True)
    kernel = (kernel / kernel.sum()).expand(3, 1, k, k)
    return F.conv2d(F.pad(img, (k // 2,) * 4, mode="replicate"), kernel, groups=3)


def photometric(img: torch.Tensor, rng: np.random.Generator, cfg: AugConfig) -> torch.Tensor:
    """Colour jitter, blur, motion blur and noise on a display-sRGB image (3, H, W) in [0, 1]."""
    x = img[None]
    x = adjust_brightness(x, float(rng.uniform(-cfg.brightness, cfg.brightness)))
    x = adjust_contrast(x, float(rng.uniform(1 - cfg.contrast, 1 + cfg.contrast)))
    x = adjust_saturation(x, float(rng.uniform(1 - cfg.saturation, 1 + cfg.saturation)))
    x = adjust_hue(x, float(rng.uniform(-cfg.hue, cfg.hue)))
    if rng.random() < cfg.blur_p:
        sigma = float(rng.uniform(*cfg.blur_sigma))
        k = 2 * max(1, int(math.ceil(2.5 * sigma))) + 1
        x = gaussian_blur2d(x, (k, k), (sigma, sigma))
    if rng.random() < cfg.motion_blur_p:
        x = motion_blur(x, rng, cfg.motion_blur_px)
    if rng.random() < cfg.noise_p:
        std = float(rng.uniform(0, cfg.noise_std))
        noise = torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
        x = x + std * noise.to(x.dtype)
    return x[0].clamp(0.0, 1.0)


def quantise(img: torch.Tensor, rng: np.random.Generator | None = None,
             cfg: AugConfig | None = None) -> torch.Tensor:
    """To 8 bits as a phone image would be: JPEG with a random quality (with ``cfg.jpeg_p``)
    or plain rounding. img (3, H, W) in [0, 1] -> (3, H, W) float32 multiples of 1/255."""
    u8 = (img.clamp(0, 1) * 255 + 0.5).to(torch.uint8).permute(1, 2, 0).numpy()
    if rng is not None and cfg is not None and rng.random() < cfg.jpeg_p:
        buf = io.BytesIO()
        quality = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
        Image.fromarray(u8).save(buf, format="JPEG", quality=quality)
        u8 = np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB"))
    return torch.from_numpy(np.array(u8, dtype=np.uint8)).permute(2, 0, 1).float() / 255.0


def prefilter(img: torch.Tensor, m: np.ndarray, limit: float = 0.75) -> tuple[torch.Tensor, np.ndarray]:
    """Antialiased downscaling of an image (C, H, W) that ``m`` shrinks by more than
    ``1 / limit``, to about the output's resolution; returns it and the affine for it
    (``m`` composed with the rescale), as predict's antialiased resize does."""
    s = math.sqrt(abs(np.linalg.det(m[:, :2])))  # output pixels per source pixel
    if s >= limit:
        return img, m
    h, w = img.shape[-2:]
    hs, ws = max(1, round(h * s)), max(1, round(w * s))
    small = F.interpolate(img[None], size=(hs, ws), mode="bilinear", align_corners=False,
                          antialias=True)[0]
    scale = np.diag([w / ws, h / hs])  # small-image pixels -> source pixels (centres exact)
    return small, np.concatenate([m[:, :2] @ scale, m[:, 2:]], axis=1)


def make_example(maps: dict[str, np.ndarray], out_hw: tuple[int, int], cfg: AugConfig,
                 rng: np.random.Generator | None, fg_threshold: float = 0.5,
                 side: str | None = None) -> dict[str, torch.Tensor]:
    """One training/validation example from decoded EXR maps.

    maps: ``rgb`` (H, W, 3) linear, ``mask`` (H, W), ``toc`` (H, W, 3), ``normal`` (H, W, 3).
    rng None (or cfg.enabled False): the identity crop (the foot crop when cfg.foot_crop_p > 0
    and cfg.enabled), no jitter (validation).
    Returns ``image`` (3, h, w) display sRGB in [0, 1] (8-bit values), ``mask`` (1, h, w),
    ``toc`` (3, h, w), ``normal`` (3, h, w), ``valid`` (1, h, w) bool, with (h, w) = out_hw,
    and with ``side`` ("left" | "right", the foot rendered) ``left`` () float: 1 for a left
    foot in the output image (a mirrored crop shows the other foot); ``paper`` (1, h, w) and
    ``has_paper`` () from :func:`paper_label`.
    """
    jitter = rng is not None and cfg.enabled
    m = example_matrix(maps["mask"], out_hw, cfg, rng, fg_threshold)
    rgb = torch.from_numpy(np.ascontiguousarray(maps["rgb"], dtype=np.float32)).permute(2, 0, 1)
    if jitter:
        rgb = rgb * float(2.0 ** rng.uniform(-cfg.exposure_stops, cfg.exposure_stops))
        rgb = white_balance(rgb, rng, cfg.white_balance)
        if rng.random() < cfg.shadow_p:
            rgb = shadow(rgb, rng, cfg.shadow_strength)
    rgb, m_rgb = prefilter(rgb, m)
    img = linear_to_srgb(_warp(rgb, m_rgb, out_hw, "bilinear"))
    if jitter:
        img = photometric(img, rng, cfg)
    img = quantise(img, rng if jitter else None, cfg)
    labels = {"mask": torch.from_numpy(np.ascontiguousarray(maps["mask"], dtype=np.float32))[None]}
    for key in ("toc", "normal"):
        labels[key] = torch.from_numpy(np.ascontiguousarray(maps[key], dtype=np.float32)).permute(2, 0, 1)
    out = warp_labels(labels, m, out_hw, fg_threshold)
    out["paper"], out["has_paper"] = paper_label(maps.get("paper"), m, out_hw)
    out["image"] = img
    if side is not None:
        mirrored = np.linalg.det(m[:, :2]) < 0
        out["left"] = torch.tensor(float((side == "left") != mirrored))
    return out
