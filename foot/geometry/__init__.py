"""Geometry the stages share: pinhole cameras and lens distortion, triangle-mesh helpers, TOC
encoding, the CPU label rasteriser and the paper's mesh metrics. Import from the module
(``foot.geometry.camera``); this package re-exports nothing."""
