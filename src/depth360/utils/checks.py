"""Input validation that names the argument and what was expected.

Every public tensor function validates its inputs with these helpers so that bad input fails at the
boundary with a :class:`ValueError` such as ``depth: expected shape (B, 1, H, W), got (2, 3, 4)``
instead of a shape error deep inside a kernel.

Value checks (NaN/inf, ranges) read tensor values and therefore synchronise with the device. They
are on by default; :func:`value_checks` turns them off inside hot loops that validated their data
once already (shape checks always run).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import torch

_VALUE_CHECKS = True


@contextlib.contextmanager
def value_checks(enabled: bool) -> Iterator[None]:
    """Enable or disable value checks (finite, ranges) inside the ``with`` block."""
    global _VALUE_CHECKS
    previous = _VALUE_CHECKS
    _VALUE_CHECKS = enabled
    try:
        yield
    finally:
        _VALUE_CHECKS = previous


def value_checks_enabled() -> bool:
    return _VALUE_CHECKS


def _fmt_shape(shape: Sequence[object]) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ")"


def check_tensor(name: str, x: object) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"{name}: expected a torch.Tensor, got {type(x).__name__}")
    return x


def check_shape(name: str, x: object, shape: Sequence[int | str | None]) -> dict[str, int]:
    """Check ``x`` against a symbolic shape such as ``("B", 1, "H", "W")``.

    Integers must match exactly, strings bind a dimension name (and must agree where repeated),
    ``None`` matches anything. Returns the bound names.
    """
    x = check_tensor(name, x)
    if x.dim() != len(shape) or not _dims_match(x.shape, shape):
        raise ValueError(f"{name}: expected shape {_fmt_shape(shape)}, got {_fmt_shape(tuple(x.shape))}")
    return {s: int(d) for s, d in zip(shape, x.shape) if isinstance(s, str)}


def _dims_match(actual: Sequence[int], expected: Sequence[int | str | None]) -> bool:
    bound: dict[str, int] = {}
    for a, e in zip(actual, expected):
        if e is None:
            continue
        if isinstance(e, int):
            if a != e:
                return False
        elif bound.setdefault(e, a) != a:
            return False
    return True


def check_same_batch(**tensors: torch.Tensor) -> int:
    sizes = {name: int(t.shape[0]) for name, t in tensors.items()}
    if len(set(sizes.values())) > 1:
        desc = ", ".join(f"{n}={s}" for n, s in sizes.items())
        raise ValueError(f"batch sizes differ: {desc}; expected all equal")
    return next(iter(sizes.values()))


def check_finite(name: str, x: torch.Tensor) -> None:
    if _VALUE_CHECKS and not bool(torch.isfinite(x).all()):
        bad = int((~torch.isfinite(x)).sum())
        raise ValueError(f"{name}: expected finite values, found {bad} NaN/inf entries")


def check_range(
    name: str,
    x: torch.Tensor,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    what: str | None = None,
) -> None:
    """Check ``low <= x <= high`` (``low < x`` if not ``low_inclusive``) and finiteness."""
    if not _VALUE_CHECKS:
        return
    check_finite(name, x)
    if low is not None:
        bad = x < low if low_inclusive else x <= low
        if bool(bad.any()):
            op = ">=" if low_inclusive else ">"
            raise ValueError(f"{name}: expected {what or 'values'} {op} {low}, got min {float(x.min()):.6g}")
    if high is not None and bool((x > high).any()):
        raise ValueError(f"{name}: expected {what or 'values'} <= {high}, got max {float(x.max()):.6g}")


def validate_batch(batch: Mapping[str, Any], prefix: str = "batch") -> None:
    """NaN/inf anywhere in a (nested) batch is an error naming the field (before it poisons the weights)."""
    for key, value in batch.items():
        name = f"{prefix}.{key}"
        if isinstance(value, Mapping):
            validate_batch(value, name)
        elif isinstance(value, torch.Tensor) and value.is_floating_point():
            check_finite(name, value)
