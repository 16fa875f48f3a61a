"""Blender armatures for the foot model's 5-DoF skeleton (see :mod:`synth.rigs.armature`)."""
