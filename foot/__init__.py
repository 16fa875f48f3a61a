"""Pure-Python core of the FOCUS foot pipeline: foot model, TOC, cameras, I/O, metrics.

Nothing in this package imports ``bpy``; Blender lives only in :mod:`synth`.
"""
