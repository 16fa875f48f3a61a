"""Stand-in feet for when no real data is at hand: the 8 stand-in scans (and the baking of TOC
and skinning onto any scan), their skin textures, and the procedural out-of-model feet.
Import from the module (``foot.standins.scans``); this package re-exports nothing."""
