"""The config dataclasses of :mod:`depth360.config` as Hydra structured-config schemas.

They are the one source of the defaults: the ``loss``, ``camera`` and ``model`` yaml files start
from these nodes (``defaults: [/schema/<name>@_here_]``) and set only what differs, so a value
changed in :mod:`depth360.config` is the value every config composes to, and a misspelt key fails
at composition (``Key 'lamda_pose' not in 'LossConfig'``) instead of deep inside the module.

:func:`register` is idempotent; ``import depth360`` calls it, so every way of composing the configs
(``train.py``, the console scripts, Hydra's compose API in the tests and notebooks) finds them.
"""

from __future__ import annotations

#: ``schema/<name>`` in Hydra's ConfigStore -> the dataclass it is built from.
SCHEMAS = {
    "loss": "LossConfig",
    "camera": "CameraConfig",
    "optim": "OptimConfig",
    "augment": "AugmentConfig",
    "evaluation": "EvalConfig",
}


def register() -> None:
    """Store every schema as ``schema/<name>`` in Hydra's ConfigStore."""
    from hydra.core.config_store import ConfigStore

    from depth360 import config

    store = ConfigStore.instance()
    for name, cls in SCHEMAS.items():
        store.store(group="schema", name=name, node=getattr(config, cls))
