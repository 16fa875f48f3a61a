"""Scene folders: calibrated views (``cameras.json``, COLMAP, Foot3D), their images and label
EXRs, and the atomic reconstruction folders; ``python -m foot.scene folder=DIR`` checks one.
Import from the module (``foot.scene.folder``); this package re-exports nothing."""
