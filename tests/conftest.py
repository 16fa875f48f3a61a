"""Shared fixtures: the built-in foot model and one stand-in scan, cached across runs.

The cache lives in ``$FOCUS_CACHE`` or ``<repo>/cache`` (git-ignored): the first run builds
the model (about 20 s) and the scan it needs (about 1 min); later runs load them.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    """Load bpy (when installed) before anything loads pymeshlab.

    Both ship an Embree library under the same name; once pymeshlab's is loaded, ``import
    bpy`` fails with ``undefined symbol: rtcGetSceneTraversable``. Loading bpy first works.
    """
    try:
        import bpy  # noqa: F401
    except ImportError:
        pass


@pytest.fixture(scope="session")
def cache_dir() -> Path:
    path = Path(os.environ.get("FOCUS_CACHE", REPO / "cache"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="session")
def foot_model(cache_dir):
    from foot.model.numpy_model import default_model
    return default_model()


@pytest.fixture(scope="session")
def standin_scan(cache_dir, foot_model) -> Path:
    """Folder of stand-in scan 1 (a left foot), generated and baked."""
    from foot.standins.scans import ensure_scans
    return ensure_scans(cache_dir, foot_model, ids=[1], progress=False)[0]


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> str:
    """A tiny trained predictor checkpoint (2 steps on tiny shards), one per test module."""
    from tests.helpers.shards import tiny_checkpoint

    return tiny_checkpoint(tmp_path_factory.mktemp("predict"))
