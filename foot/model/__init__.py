"""The foot model: FIND's field (torch) and its numpy and torch sides, the 5-DoF rig and the
one Levenberg-Marquardt solver and fit of FIND. Import from the module
(``foot.model.numpy_model``); this package re-exports nothing."""
