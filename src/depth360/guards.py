"""Guards that stop a run before bad numbers reach its weights.

A loss can be finite while its gradient is not: a ``torch.where`` whose unused branch is inf, a norm
or square root at zero, an ``acos`` at exactly 1. One such optimizer step writes NaN into every weight
the gradient touches; the next forward pass then fails somewhere unrelated (a projection complaining
about NaN points) and the state saved on that failure is already ruined. :class:`FiniteGradients`
checks every gradient just before the optimizer step (after DDP's all-reduce, so every rank decides
the same) and raises :class:`NonFiniteGradientError` naming the parameters. The weights are still
those of the last finished step, and that is the state :class:`~depth360.checkpointing.LatestCheckpoint`
saves on the exception.

Under fp16 mixed precision (a ``GradScaler``) inf gradients are expected: the scaler skips that step
and lowers its scale, so the check stands aside there.
"""

from __future__ import annotations

from collections.abc import Iterable

import lightning as L
import torch
from torch import nn

__all__ = ["FiniteGradients", "NonFiniteGradientError", "nonfinite_gradients"]


class NonFiniteGradientError(FloatingPointError):
    """A gradient held NaN or inf before the optimizer step (the weights were not updated)."""


def nonfinite_gradients(named_parameters: Iterable[tuple[str, nn.Parameter]]) -> list[tuple[str, int, int]]:
    """``(name, non-finite entries, entries)`` of every parameter whose ``.grad`` holds NaN or inf.

    Parameters without a gradient are skipped. The screen is one sum per tensor (a NaN or inf entry
    makes it non-finite), read in one device synchronisation: 14 ms for the 34 M parameters of the
    dual-fisheye model on one CPU thread, where ``isfinite(g).all()`` per tensor takes 310 ms. Only the
    tensors it flags are counted entry by entry (a sum that overflows from finite entries is not a
    finding).
    """
    named = [(n, p.grad) for n, p in named_parameters if p.grad is not None]
    if not named:
        return []
    screen = torch.isfinite(torch.stack([g.sum() for _, g in named]))
    if bool(screen.all()):
        return []
    found = []
    for i in (~screen).nonzero().flatten().tolist():
        name, g = named[i]
        bad = int((~torch.isfinite(g)).sum())
        if bad:
            found.append((name, bad, g.numel()))
    return found


def _uses_grad_scaler(trainer: L.Trainer) -> bool:
    return getattr(getattr(trainer, "precision_plugin", None), "scaler", None) is not None


class FiniteGradients(L.Callback):
    """Raise :class:`NonFiniteGradientError` before an optimizer step whose gradients are not finite.

    Args:
        max_names: how many offending parameters the message lists (the count is always given).
    """

    def __init__(self, max_names: int = 8) -> None:
        if max_names < 1:
            raise ValueError(f"callbacks.finite_gradients.max_names: expected >= 1, got {max_names}")
        self.max_names = max_names

    def on_before_optimizer_step(self, trainer: L.Trainer, pl_module: L.LightningModule, optimizer) -> None:
        if _uses_grad_scaler(trainer):
            return
        bad = nonfinite_gradients(pl_module.named_parameters())
        if not bad:
            return
        listed = ", ".join(f"{n} ({k} of {size})" for n, k, size in bad[: self.max_names])
        more = f" and {len(bad) - self.max_names} more" if len(bad) > self.max_names else ""
        raise NonFiniteGradientError(
            f"step {trainer.global_step}: non-finite gradients in {len(bad)} parameter tensors: "
            f"{listed}{more}. The optimizer step was not taken, so the weights (and the last.ckpt saved "
            "on this error) are those of the last finished step. A learning rate that is too high "
            "(model.optim.lr, or model.optim.camera_lr_scale for the camera) is the usual cause; resume "
            "with ckpt_path= after changing it."
        )
