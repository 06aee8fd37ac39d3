"""Depth360: self-supervised 360-degree depth, pose and camera learning.

Subpackages: ``cameras`` (camera models, the learnable axisymmetric model), ``geometry`` (rigid
transforms, robot rig, velocity integration, footprint), ``nets``, ``losses``, ``data``, ``sim``.

:data:`CONF_DIR` is the folder of every tool's Hydra configs, shipped inside the package
(``conf/`` at the repository root links to it).
"""

from pathlib import Path

__version__ = "0.1.0"

#: The Hydra configs of every tool (``train``, ``eval``, ``predict``, ``export``, ``sim/``,
#: ``import_theta/``), inside the installed package.
CONF_DIR = Path(__file__).resolve().parent / "conf"

# The config dataclasses are the configs' schemas (depth360.schemas): registered on import so that
# every way of composing the configs finds them.
from depth360 import schemas as _schemas  # noqa: E402

_schemas.register()
