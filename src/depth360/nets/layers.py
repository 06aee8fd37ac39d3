"""Small building blocks shared by the networks."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _conv3x3_input(x: torch.Tensor, skip: torch.Tensor | None, upsample: bool) -> torch.Tensor:
    """What a decoder convolution reads: ``x`` (2x upsampled if asked), the skip map concatenated,
    reflection-padded by one pixel."""
    if upsample:
        x = upsample2x(x)
    if skip is not None:
        x = torch.cat([x, skip], dim=1)
    return F.pad(x, (1, 1, 1, 1), mode="reflect")


class _Conv3x3RebuiltInput(torch.autograd.Function):
    """A 3x3 convolution of :func:`_conv3x3_input` that keeps the input's parts for backward and
    rebuilds the padded input there (copies, no arithmetic), instead of keeping the padded copy.

    The parts are kept anyway (the previous ELU's output, the encoder's skip map) or a quarter of its
    size (the map before upsampling), so the decoder's convolutions keep nothing of their own: a
    third of the decoder's activation memory at monodepth2's setting (docs/performance.md)."""

    @staticmethod
    def forward(ctx, weight, bias, x, skip, upsample):
        ctx.upsample = upsample
        ctx.save_for_backward(weight, x, skip)
        return F.conv2d(_conv3x3_input(x, skip, upsample), weight, bias)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        weight, x, skip = ctx.saved_tensors
        need_w, need_b, need_x, need_skip = ctx.needs_input_grad[:4]
        x = x.detach().requires_grad_(need_x)
        skip = skip.detach().requires_grad_(need_skip) if skip is not None else None
        with torch.enable_grad():
            padded = _conv3x3_input(x, skip, ctx.upsample)
        bias_sizes = [weight.shape[0]] if need_b else None
        mask = [need_x or need_skip, need_w, need_b]
        g_in, g_w, g_b = torch.ops.aten.convolution_backward(
            grad, padded.detach(), weight, bias_sizes, [1, 1], [0, 0], [1, 1], False, [0, 0], 1, mask
        )
        g_x = g_skip = None
        if g_in is not None:
            wanted = [t for t in (x, skip) if t is not None and t.requires_grad]
            grads = iter(torch.autograd.grad(padded, wanted, g_in))
            g_x = next(grads) if need_x else None
            g_skip = next(grads) if need_skip else None
        return g_w, g_b, g_x, g_skip, None


class Conv3x3(nn.Module):
    """3x3 convolution with reflection padding: ``(B, C_in, H, W) -> (B, C_out, H, W)``.

    Reflection (not zero) padding keeps the image border from reading as a dark frame, which
    would otherwise show up as a depth artefact along the edges (monodepth2's choice).

    ``forward(x, skip=None, upsample=False)`` convolves ``cat([upsample2x(x) if upsample else x,
    skip])``, the decoder's step after each upsampling. When training on CPU the padded input is
    rebuilt in backward rather than kept (the same gradients; :class:`_Conv3x3RebuiltInput`).
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, kernel_size=3)

    def forward(
        self, x: torch.Tensor, skip: torch.Tensor | None = None, upsample: bool = False
    ) -> torch.Tensor:
        w, b = self.conv.weight, self.conv.bias
        train = torch.is_grad_enabled() and (x.requires_grad or w.requires_grad)
        if x.device.type == "cpu" and train and not torch.jit.is_tracing():
            return _Conv3x3RebuiltInput.apply(w, b, x, skip, upsample)
        return self.conv(_conv3x3_input(x, skip, upsample))


class _ELUFromExp(torch.autograd.Function):
    """In-place ELU (alpha 1) whose negative part is ``exp(x) - 1`` (:func:`_elu_from_exp_`); the
    backward is PyTorch's ELU backward from the output, as for ``nn.ELU(inplace=True)``, so only the
    output is kept."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        # In place, as nn.ELU(inplace=True): the input (a convolution's output, which its backward
        # does not need) becomes the output, so only one temporary of its size is allocated.
        y = _elu_from_exp_(x)
        ctx.mark_dirty(y)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return torch.ops.aten.elu_backward(grad, 1.0, 1.0, 1.0, True, y)


def _elu_from_exp_(x: torch.Tensor) -> torch.Tensor:
    """In place on ``x``. Arithmetic, not torch.where (2.5x slower here): for x > 0 the exp term is
    exactly 0."""
    positive = x.clamp(min=0.0)
    return x.clamp_(max=0.0).exp_().sub_(1.0).add_(positive)


def elu(x: torch.Tensor, inplace: bool = False) -> torch.Tensor:
    """ELU with alpha 1: ``x`` for ``x > 0``, else ``exp(x) - 1`` (same shape as ``x``); with
    ``inplace`` (as ``nn.ELU(inplace=True)``) the result overwrites ``x`` when training.

    On CPU ``torch.nn.functional.elu`` evaluates ``expm1``, which this build of PyTorch does not
    vectorise: 8x the time of ``exp`` (docs/performance.md). This form takes a fifth of its time, and
    the decoder's activations at full resolution are several per cent of a training step; it differs
    from ``expm1`` by float rounding at magnitude 1 (absolute, ~6e-8). GPU tensors and traced graphs
    (the exports: ``torch.jit.freeze`` trips over the expression, ONNX has its own Elu) keep
    ``torch.nn.functional.elu``.
    """
    if x.device.type != "cpu" or torch.jit.is_tracing():
        return F.elu(x, inplace=inplace)
    if x.requires_grad:
        return _ELUFromExp.apply(x if inplace and not x.is_leaf else x.clone())
    return _elu_from_exp_(x if inplace else x.clone())


class ConvBlock(nn.Module):
    """:class:`Conv3x3` followed by ELU: ``(B, C_in, H, W) -> (B, C_out, H, W)``."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = Conv3x3(in_channels, out_channels)

    def forward(
        self, x: torch.Tensor, skip: torch.Tensor | None = None, upsample: bool = False
    ) -> torch.Tensor:
        """See :meth:`Conv3x3.forward`."""
        return elu(self.conv(x, skip, upsample), inplace=True)


def upsample2x(x: torch.Tensor) -> torch.Tensor:
    """Nearest-neighbour 2x upsampling: ``(B, C, H, W) -> (B, C, 2H, 2W)``."""
    return F.interpolate(x, scale_factor=2, mode="nearest")
