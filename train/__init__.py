"""The FOCUS-style per-pixel predictor: data pipeline, network, losses, training and predict.

``python -m train`` trains (``conf/train.yaml``), ``python -m train.predict`` writes prediction
EXRs. Pure functions live in :mod:`train.augment`, :mod:`train.losses`, :mod:`train.metrics`;
the stateful run is :mod:`train.loop`.
"""
