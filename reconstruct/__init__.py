"""Reconstruction from calibrated views of TOC/normal maps: FOCUS-SfM, FOCUS-O, evaluation.

``python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N``;
``python -m reconstruct.eval scene=DIR``.
"""
