"""The foot model: FIND's field (numpy, weights from its ONNX export), the model and its
batched F, the 5-DoF rig and the one Levenberg-Marquardt solver and fit of FIND. Import from
the modules (``foot.model.numpy_model``); this package re-exports nothing."""
