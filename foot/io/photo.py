"""Photo reading in one place: any photo a phone, a scanner or an editor writes -> upright RGB.

:func:`read_photo` returns ``(H, W, 3)`` float32 display sRGB in [0, 1], turned upright as its
EXIF orientation says. What it accepts, and how:

* 8-bit RGB, grey (``L``), bilevel (``1``), palette (``P``), YCbCr and CMYK: Pillow's
  conversion to RGB (a JPEG's Adobe-inverted CMYK is undone by Pillow's decoder);
* 16-bit grey (``I;16``, ``I;16B``, ``I``): scaled by 1/65535, never clipped to white;
  16-bit RGB(A) PNGs come from Pillow's decoder as their high bytes (scaled, not clipped);
* an alpha channel (``RGBA``, ``LA``, ``PA``, ``P`` with transparency) is composited over
  white (what a viewer shows on a white page); a fully opaque alpha changes nothing;
* anything else (floating-point or 32-bit integer images, LAB, HSV, a truncated or
  unreadable file, an image over Pillow's pixel limit) raises :class:`PhotoError` naming
  the file and the reason.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageOps

#: modes converted by Pillow to RGB as they are (no alpha, 8 bits)
_PLAIN = ("RGB", "L", "1", "P", "YCbCr", "CMYK", "RGBX")
#: modes with an alpha channel (composited over white)
_ALPHA = ("RGBA", "LA", "PA", "RGBa", "La")
#: 16-bit grey modes, scaled by 1/65535
_GREY16 = ("I;16", "I;16B", "I;16L", "I;16N")


class PhotoError(ValueError):
    """A photo that cannot be read or is of a kind not accepted; the message names the file."""


def read_photo(path) -> np.ndarray:
    """``path`` -> (H, W, 3) float32 display sRGB in [0, 1], upright (see module doc)."""
    path = Path(path)
    try:
        with Image.open(path) as im:
            im.load()
            im = _upright(im)
            return _to_rgb(im, path)
    except PhotoError:
        raise
    except Image.DecompressionBombError as e:
        raise PhotoError(f"cannot read photo {path}: too many pixels ({e})") from None
    except FileNotFoundError:
        raise PhotoError(f"cannot read photo {path}: no such file") from None
    except (OSError, ValueError, SyntaxError, EOFError) as e:
        raise PhotoError(f"cannot read photo {path}: {_reason(e)}") from None


def _reason(e: BaseException) -> str:
    text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    if "cannot identify image file" in text:
        return "not an image Pillow can read (JPEG or PNG expected)"
    if "truncated" in text:
        return "the file is truncated (a partial download or copy?)"
    return text


def _upright(im: Image.Image) -> Image.Image:
    """``im`` turned as its EXIF orientation tag says (phone photos store the sensor's rows);
    a broken EXIF block is ignored (the pixels are still good)."""
    try:
        return ImageOps.exif_transpose(im)
    except Exception:  # noqa: BLE001  (Pillow raises many kinds on malformed EXIF)
        return im


def _to_rgb(im: Image.Image, path: Path) -> np.ndarray:
    """A loaded Pillow image -> (H, W, 3) float32 in [0, 1]; PhotoError for other kinds."""
    mode = im.mode
    if mode == "P" and "transparency" in im.info:
        im, mode = im.convert("RGBA"), "RGBA"
    if mode in _GREY16 or (mode == "I" and _is_16bit(im)):
        grey = np.asarray(im, dtype=np.float32) / 65535.0
        return np.repeat(np.clip(grey, 0.0, 1.0)[..., None], 3, axis=2)
    if mode in _ALPHA:
        rgba = np.asarray(im.convert("RGBA"), dtype=np.float32) / 255.0
        a = rgba[..., 3:]
        return rgba[..., :3] * a + (1.0 - a)
    if mode in _PLAIN:
        return np.asarray(im.convert("RGB"), dtype=np.float32) / 255.0
    raise PhotoError(f"cannot read photo {path}: {_mode_words(mode)} images are not accepted "
                     "(give an 8- or 16-bit RGB or grey JPEG/PNG)")


def _is_16bit(im: Image.Image) -> bool:
    """Whether a 32-bit integer ('I') image holds 16-bit values (older Pillows open 16-bit
    grey PNGs as 'I')."""
    lo, hi = im.getextrema()
    return im.format == "PNG" and lo >= 0 and hi <= 65535


def _mode_words(mode: str) -> str:
    return {"F": "floating-point", "I": "32-bit integer", "LAB": "CIELAB", "HSV": "HSV"}.get(mode, f"{mode}-mode")


def to_uint8(rgb: np.ndarray) -> np.ndarray:
    """Float RGB in [0, 1] -> uint8 (rounded)."""
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
