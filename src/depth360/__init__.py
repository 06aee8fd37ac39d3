"""Depth360: self-supervised 360-degree depth, pose and camera learning.

Subpackages: ``cameras`` (camera models, the learnable axisymmetric model), ``geometry`` (rigid
transforms, robot rig, velocity integration, footprint), ``nets``, ``losses``, ``data``, ``sim``.
"""

__version__ = "0.1.0"
