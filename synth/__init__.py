"""Synthetic data generation with headless Blender (the PyPI ``bpy`` module).

Layout:

* :mod:`synth.config`, :mod:`synth.spec`: frozen hyperparameters and the pure-Python sampler
  that turns ``(seed, sample index)`` into a JSON job spec (no ``bpy``);
* :mod:`synth.assets`: scan / HDRI / texture folders, validated with clear errors (no ``bpy``);
* :mod:`synth.labels`: Blender pass channels -> the project's label maps (numpy only);
* :mod:`synth.blender`: the only ``bpy`` adapter (imported lazily); :mod:`synth.shaders` and
  :mod:`synth.rigs` build node trees and armatures through it;
* :mod:`synth.render`: applies a spec in Blender and returns label maps;
* :mod:`synth.jobs`: resumable shard jobs and the spawn pool; :mod:`synth.dataset` and
  :mod:`synth.scene` are the command-line entry points.

Importing :mod:`synth` never imports ``bpy``.
"""
