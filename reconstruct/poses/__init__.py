"""Cameras of photos taken without calibration: from TOC matches (``toc_poses``), scaled and
floored by a reference the foot stands on (``reference``: the printed ArUco board of
``scale`` or a plain sheet, ``sheet`` / ``sheet_outline`` / ``sheet_fit``), and which foot
it is (``side``). ``python -m reconstruct.poses`` reads its keys (``args``) and runs
:mod:`reconstruct.poses.command`.
Import from the module; this package re-exports nothing."""
