"""The CNN's 2 x 2 max-pooling, computed faster on the CPU with torch's own numbers.

``nn.MaxPool2d(2)`` on a contiguous (NCHW) tensor runs torch's CPU kernel that is not vectorised
across channels: on the note detector's batches (64 x 32 x 24 x 34 and 64 x 64 x 12 x 17) its
forward pass took 10 and 5 ms of about 22 ms per training step (session 27, one thread). The
channels-last kernel does the same comparisons (each window read row by row, the first largest
value kept, windows that do not fit dropped) vectorised over the channels. :class:`MaxPool2x2`
uses it on a channels-last copy, hands the next layer a contiguous result again (so its
convolution, and every number after it, is unchanged) and, in the backward pass, adds each
output's gradient into zeros at its window's largest input, as torch's backward does. Values and
gradients equal ``nn.MaxPool2d(2)``'s bit for bit (``tests/test_piano_hand_speed.py``).

This module imports torch: import it where torch is wanted (the networks import it lazily).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F


class _FirstMaxPool2x2(torch.autograd.Function):
    """2 x 2, stride 2 max-pooling of an (N, C, H, W) tensor: the channels-last kernel forward,
    a scatter-add of the gradient into the input's planes backward."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        pooled, index = F.max_pool2d(x.contiguous(memory_format=torch.channels_last), 2,
                                     return_indices=True)
        if ctx.needs_input_grad[0]:
            ctx.save_for_backward(index)
            ctx.input_shape = x.shape
        return pooled.contiguous()

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        (index,) = ctx.saved_tensors
        n, channels, height, width = ctx.input_shape
        out = torch.zeros((n, channels, height * width), dtype=grad.dtype, device=grad.device)
        # index: each output's largest input as a flat position in its (H, W) plane
        out.scatter_add_(2, index.contiguous().view(n, channels, -1),
                         grad.contiguous().view(n, channels, -1))
        return out.view(n, channels, height, width)


class MaxPool2x2(torch.nn.Module):
    """``nn.MaxPool2d(2)`` (no padding, floor mode) with the same values and gradients, faster
    on the CPU (see the module docstring). Inputs: (N, C, H, W) float tensors."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _FirstMaxPool2x2.apply(x)
