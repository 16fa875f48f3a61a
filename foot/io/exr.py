"""Single-part, flat-channel EXR files for labels and predictions.

Channel names, types and meanings are those of ``docs/conventions.md``:

=========================== ========================================== =======
channels                    meaning                                     type
=========================== ========================================== =======
``rgb.R rgb.G rgb.B``       linear scene RGB (shards)                   half
``mask``                    coverage (labels) / probability (preds)     half
``toc.x toc.y toc.z``       TOC in [0, 1]^3, 0 off the foot             float
``toc_std.x .y .z``         predicted TOC standard deviation            float
``normal.x .y .z``          unit normal, OpenCV camera frame            half
``normal_unc``              predicted expected angular error, degrees   float
``depth``                   planar depth (+Z camera), metres, 0 off     float
``left``                    predicted probability of a left foot        half
=========================== ========================================== =======

:func:`write_maps` / :func:`read_maps` work on *maps*: ``{"rgb": (H, W, 3), "toc": (H, W, 3),
"mask": (H, W), ...}``; :func:`write_exr` / :func:`read_exr` on flat channel dicts.
Compression is ZIP (lossless); lossy codecs are never used.
"""
from __future__ import annotations

import io
import os
from pathlib import Path
from typing import BinaryIO, Union

import numpy as np
import OpenEXR
from foot.io.atomic import atomic_path

#: map name -> (channel suffixes, numpy dtype stored in the file)
MAPS: dict[str, tuple[tuple[str, ...], type]] = {
    "rgb": (("R", "G", "B"), np.float16),
    "mask": ((), np.float16),
    "toc": (("x", "y", "z"), np.float32),
    "toc_std": (("x", "y", "z"), np.float32),
    "normal": (("x", "y", "z"), np.float16),
    "normal_unc": ((), np.float32),
    "depth": ((), np.float32),
    "left": ((), np.float16),
    "paper": ((), np.float16),
}

Target = Union[str, os.PathLike, BinaryIO]


def channel_names(name: str) -> list[str]:
    """Flat EXR channel names of a map, e.g. ``toc`` -> ``['toc.x', 'toc.y', 'toc.z']``."""
    if name not in MAPS:
        raise KeyError(f"unknown map {name!r}; known: {sorted(MAPS)}")
    suffixes, _ = MAPS[name]
    return [f"{name}.{s}" for s in suffixes] if suffixes else [name]


def maps_to_channels(maps: dict[str, np.ndarray], float_normals: bool = False) -> dict[str, np.ndarray]:
    """Split maps (H, W[, C]) into flat channels with the stored dtypes."""
    shape = None
    out: dict[str, np.ndarray] = {}
    for name, arr in maps.items():
        arr = np.asarray(arr)
        names = channel_names(name)
        hw = arr.shape[:2]
        if shape is None:
            shape = hw
        if hw != shape:
            raise ValueError(f"map {name!r} is {hw}, others are {shape}")
        if arr.ndim != (3 if len(names) > 1 else 2) or (len(names) > 1 and arr.shape[2] != len(names)):
            raise ValueError(f"map {name!r} must be (H, W{', %d' % len(names) if len(names) > 1 else ''}), got {arr.shape}")
        dtype = np.float32 if (name == "normal" and float_normals) else MAPS[name][1]
        planes = [arr] if len(names) == 1 else [arr[..., k] for k in range(len(names))]
        for cname, plane in zip(names, planes):
            out[cname] = np.ascontiguousarray(plane, dtype=dtype)
    return out


def channels_to_maps(channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Group flat channels into float32 maps; unknown channels are kept under their own name."""
    maps: dict[str, np.ndarray] = {}
    used = set()
    for name in MAPS:
        names = channel_names(name)
        if all(n in channels for n in names):
            planes = [channels[n].astype(np.float32) for n in names]
            maps[name] = planes[0] if len(planes) == 1 else np.stack(planes, axis=-1)
            used.update(names)
    for n, arr in channels.items():
        if n not in used:
            maps[n] = arr.astype(np.float32)
    return maps


def write_exr(target: Target, channels: dict[str, np.ndarray]) -> None:
    """Write flat channels (each (H, W), float16 or float32) as one single-part ZIP EXR.

    A path target is written atomically (temporary name, then rename).
    """
    if not channels:
        raise ValueError("no channels to write")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    chans = {k: np.ascontiguousarray(v) for k, v in channels.items()}  # File() adopts the dict
    for k, v in chans.items():
        if v.ndim != 2 or v.dtype not in (np.float16, np.float32):
            raise ValueError(f"channel {k!r} must be a 2-D float16/float32 array, got {v.dtype} {v.shape}")
    f = OpenEXR.File(header, chans)
    if isinstance(target, (str, os.PathLike)):
        with atomic_path(target) as tmp:  # a failed write leaves no temp file behind
            f.write(str(tmp))
    else:
        f.write(target)


def read_exr(source: Target | bytes) -> dict[str, np.ndarray]:
    """Read every channel of every part of an EXR (path, bytes or file object) as arrays."""
    if isinstance(source, (bytes, bytearray)):
        source = io.BytesIO(source)
    name = str(source) if isinstance(source, (str, os.PathLike)) else "<stream>"
    if isinstance(source, (str, os.PathLike)) and not Path(source).is_file():
        raise FileNotFoundError(f"EXR file not found: {source}")
    try:
        f = OpenEXR.File(source if not isinstance(source, os.PathLike) else str(source),
                         separate_channels=True)
        out = {}
        for part in f.parts:
            for cname, ch in part.channels.items():
                out[cname] = np.asarray(ch.pixels)
    except Exception as e:  # OpenEXR raises bare RuntimeErrors
        raise ValueError(f"cannot read EXR {name}: {e}") from e
    if not out:  # OpenEXR reads a truncated file as one with no channels
        raise ValueError(f"cannot read EXR {name}: no channels (a truncated or damaged file?)")
    return out


def write_maps(target: Target, maps: dict[str, np.ndarray], float_normals: bool = False) -> None:
    """Write maps (see module doc) to one EXR."""
    write_exr(target, maps_to_channels(maps, float_normals=float_normals))


def read_maps(source: Target | bytes) -> dict[str, np.ndarray]:
    """Read an EXR into float32 maps: ``toc`` (H, W, 3), ``mask`` (H, W), ..."""
    return channels_to_maps(read_exr(source))


def encode_maps(maps: dict[str, np.ndarray], float_normals: bool = False) -> bytes:
    """Maps -> EXR bytes (for webdataset samples)."""
    buf = io.BytesIO()
    write_maps(buf, maps, float_normals=float_normals)
    return buf.getvalue()
