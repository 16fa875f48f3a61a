"""Shader node-tree builders (need ``bpy`` through :mod:`synth.blender`; import is side-effect free).

* :mod:`synth.shaders.toc`: the TOC AOV, the label override material, a TOC emission material;
* :mod:`synth.shaders.skin`: the scan-textured skin with random tint/roughness/subsurface;
* :mod:`synth.shaders.floor`: image-texture floors and >= 20 procedural floor kinds;
* :mod:`synth.shaders.world`: HDRI environments and the procedural sky.
"""
