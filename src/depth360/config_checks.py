"""Config errors that name the key: checked before anything is built.

* :func:`check_types` compares every value of an instantiated group (``trainer``, ``data``,
  ``model`` and the model's sub-sections) with the annotation of the parameter it feeds, so
  ``trainer.max_steps=abc`` is ``trainer.max_steps: expected int, got 'abc' (str)`` instead of a
  ``TypeError`` from deep inside the constructor.
* :func:`check_output_dir` makes sure the run folder can be written (``paths.output_dir``).
* :func:`check_ckpt_path` makes sure a ``ckpt_path`` to resume from is a readable checkpoint.
"""

from __future__ import annotations

import collections.abc as cabc
import inspect
import os
import tempfile
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException


class ConfigError(ValueError):
    """A config value of the wrong type or a path that cannot be used; names the key."""


def _describe(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if tp is type(None):
        return "null"
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (tuple, list, cabc.Sequence) or tp in (tuple, list):
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} ({', '.join(_describe(a) for a in args)})"
        return f"a list of {_describe(args[0])}" if args else "a list"
    if origin in (dict, cabc.Mapping) or tp in (dict, Mapping):
        return "a mapping"
    return getattr(tp, "__name__", str(tp))


def accepts(tp: Any, value: Any) -> bool:
    """Whether ``value`` (plain Python from YAML) fits annotation ``tp``; unknown constructs pass."""
    if tp is Any or tp is inspect.Parameter.empty:
        return True
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return any(accepts(a, value) for a in args)
    if tp is type(None):
        return value is None
    if origin is typing.Literal:
        return value in args
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    if origin in (tuple, list, cabc.Sequence) or tp in (tuple, list):
        if not isinstance(value, list | tuple):
            return False
        if origin is tuple and args and args[-1] is not Ellipsis:
            return len(value) == len(args) and all(accepts(a, v) for a, v in zip(args, value))
        inner = args[0] if args else Any
        return all(accepts(inner, v) for v in value)
    if origin in (dict, cabc.Mapping) or tp in (dict, Mapping):
        return isinstance(value, dict)
    if tp in (Path, os.PathLike):
        return isinstance(value, str | Path)
    if (
        isinstance(tp, type)
        and value is not None
        and isinstance(value, str | int | float | bool | list | dict)
    ):
        # A plain YAML value for a parameter of another type (an object, e.g. a timedelta):
        # only the plain types above can come from a config file.
        return isinstance(value, tp)
    return True


def _hints(fn: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(fn)
    except Exception:  # unresolvable annotations: nothing to check against
        return {}


def check_fields(values: Mapping[str, Any], hints: Mapping[str, Any], where: str) -> None:
    """Each ``values[k]`` against ``hints[k]``; the first mismatch is a :class:`ConfigError`."""
    for key, value in values.items():
        if key in hints and not accepts(hints[key], value):
            raise ConfigError(
                f"{where}.{key}: expected {_describe(hints[key])}, got {value!r} ({type(value).__name__})"
            )


def _target_init(target: str) -> Any:
    obj = hydra.utils.get_class(target) if "." in target else None
    return obj.__init__ if isinstance(obj, type) else obj


def check_group(cfg: Any, where: str) -> None:
    """A ``_target_`` group's values against the target's constructor annotations."""
    if not isinstance(cfg, Mapping) or "_target_" not in cfg:
        return
    try:
        init = _target_init(str(cfg["_target_"]))
    except Exception:  # a target that cannot be imported fails in instantiate, with Hydra's message
        return
    values = {k: v for k, v in cfg.items() if not k.startswith("_")}
    check_fields(values, _hints(init), where)


def check_types(cfg: DictConfig) -> None:
    """The ``trainer``, ``data`` and ``model`` groups (and the model's sections) of a training config."""
    try:
        resolved = OmegaConf.to_container(cfg, resolve=True)
    except MissingMandatoryValue as exc:
        raise ConfigError(f"{exc.full_key}: a value is required (set {exc.full_key}=...)") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{getattr(exc, 'full_key', '') or 'config'}: {exc}") from None
    assert isinstance(resolved, dict)
    for group in ("trainer", "data", "model"):
        check_group(resolved.get(group), group)
    model = resolved.get("model")
    if isinstance(model, dict) and str(model.get("_target_", "")).startswith("depth360.module."):
        from depth360 import module as m

        sections = {
            "camera": m.CameraConfig,
            "loss": m.LossConfig,
            "optim": m.OptimConfig,
            "augment": m.AugmentConfig,
            "evaluation": m.EvalConfig,
        }
        for name, cls in sections.items():
            section = model.get(name)
            if isinstance(section, dict):
                hints = typing.get_type_hints(cls)
                check_fields({k: v for k, v in section.items() if k in hints}, hints, f"model.{name}")
    for key in ("seed",):
        if key in resolved and not accepts(int, resolved[key]):
            raise ConfigError(f"{key}: expected int, got {resolved[key]!r} ({type(resolved[key]).__name__})")


def check_output_dir(path: Any, key: str = "paths.output_dir") -> Path:
    """The run folder exists (or can be made) and accepts a file; else one error naming it."""
    out = Path(str(path)).expanduser()
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ConfigError(
            f"{key}: cannot write the run folder {out} ({exc.strerror or exc}); expected a writable "
            "folder (set hydra.run.dir=<dir> or paths.output_dir=<dir>)"
        ) from None
    return out


def check_run_dir_arg(argv: list[str], default: str = "outputs") -> None:
    """Before Hydra starts: the run folder of ``hydra.run.dir=`` / ``hydra.sweep.dir=`` (or the
    default ``outputs/``) can be created - Hydra makes it before the job runs, with a traceback.

    Only the part before the first interpolation (``${...}``) is checked: the deepest existing
    folder on the way must be a writable folder.
    """
    keys = ("hydra.run.dir", "hydra.sweep.dir")
    given = [
        (a.split("=", 1)[0].lstrip("+"), a.split("=", 1)[1])
        for a in argv
        if a.lstrip("+").split("=", 1)[0] in keys
    ]
    for key, value in given or [("hydra.run.dir", default)]:
        literal = value.split("${", 1)[0]
        path = Path(literal or ".").expanduser().absolute()
        probe = path
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if not probe.is_dir():
            raise ConfigError(
                f"{key}: cannot create the run folder {value} ({probe} is a file, not a folder); "
                "expected a writable folder"
            )
        if not os.access(probe, os.W_OK | os.X_OK):
            raise ConfigError(
                f"{key}: cannot create the run folder {value} ({probe} is not writable); "
                "expected a writable folder"
            )


def check_ckpt_path(ckpt: Any, key: str = "ckpt_path") -> None:
    """A checkpoint to resume from exists and is a readable Depth360 checkpoint (Lightning's
    ``last`` / ``hpc`` keywords pass: Lightning looks them up)."""
    if ckpt is None or str(ckpt) in ("last", "hpc", "registry"):
        return
    from depth360.inference import checkpoint_path, read_checkpoint

    try:
        read_checkpoint(checkpoint_path(ckpt, key), key)
    except (OSError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
