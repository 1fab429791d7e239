"""The two perception networks of paper 000 (Methods, "Structure of the ANN"), in torch.

* Note detector: conv(32) -> max-pool -> conv(64) -> max-pool -> dense(64, ReLU) -> dense(64, ReLU)
  -> softmax over the keys (the paper's four; one class per key of the ``keys`` config); 5 epochs.
* Intensity estimator: dense(32, ReLU) -> 4-way softmax; 20 epochs.

Both: Adam, categorical cross-entropy (softmax is folded into the loss; :func:`predict` applies it).
torch is imported inside the functions (it is slow to import).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

N_CLASSES = 4


def build_cnn(n_bands: int, n_frames: int, channels: int = 1, n_classes: int = N_CLASSES) -> Any:
    """The note-detector CNN for inputs of shape (channels, n_bands, n_frames), one output per
    key (``n_classes``; the paper's four)."""
    import torch.nn as nn

    h, w = n_bands, n_frames
    for _ in range(2):
        h, w = max(1, h // 2), max(1, w // 2)
    return _note_cnn_class()(
        nn.Conv2d(channels, 32, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2, ceil_mode=False),
        nn.Conv2d(32, 64, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2, ceil_mode=False),
        nn.Flatten(), nn.Linear(64 * h * w, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(),
        nn.Linear(64, n_classes))


def relu_max_pool2(x: Any) -> Any:
    """``nn.MaxPool2d(2)(nn.ReLU()(x))`` for x of shape (n, channels, h, w), h and w >= 2, bit for
    bit: the same outputs and, in training, the same gradient of x (``tests/test_piano_hand_speed.py``).

    torch's max-pool kernel for this layout (one output at a time, with its index) cost as much
    CPU as the convolutions' forward passes (README, "Speed, twelfth pass"). Here the pool is
    four strided views and three
    elementwise maxima, the ReLU is applied to the quarter-size result (max and ReLU commute),
    and the backward pass sends each output's gradient, where the ReLU passes it, to the first
    maximum of its 2 x 2 window in row-major order, as torch's kernel chooses (ties included);
    0.0 is added to every gradient as torch's zero-filled accumulation does (no -0.0)."""
    return _relu_max_pool2_function().apply(x)


@functools.lru_cache(maxsize=None)
def _relu_max_pool2_function() -> Any:
    """The autograd function of :func:`relu_max_pool2` (made once, torch imported late)."""
    import torch

    class ReluMaxPool2(torch.autograd.Function):
        """relu, then 2 x 2 max-pooling with stride 2 (a trailing odd row / column is dropped)."""

        @staticmethod
        def forward(ctx: Any, x: Any) -> Any:
            h, w = x.shape[2] // 2 * 2, x.shape[3] // 2 * 2
            a, b = x[:, :, 0:h:2, 0:w:2], x[:, :, 0:h:2, 1:w:2]
            c, d = x[:, :, 1:h:2, 0:w:2], x[:, :, 1:h:2, 1:w:2]
            top, bottom = torch.maximum(a, b), torch.maximum(c, d)
            peak = torch.maximum(top, bottom)
            if not ctx.needs_input_grad[0]:
                return peak.clamp_min_(0.0)
            # exact 0.0 / 1.0: 1.0 where the window's first maximum is not in its top row, and
            # where it is not in the left column of its row (the differences are >= 0)
            below, right_top, right_bottom = (torch.sign(peak - top), torch.sign(top - a),
                                              torch.sign(bottom - c))
            out = peak.clamp_min_(0.0)
            ctx.shape = x.shape
            ctx.save_for_backward(out, below, right_top, right_bottom)
            return out

        @staticmethod
        def backward(ctx: Any, grad_out: Any) -> Any:
            out, below, right_top, right_bottom = ctx.saved_tensors
            height, width = ctx.shape[2], ctx.shape[3]
            h, w = height // 2 * 2, width // 2 * 2
            passed = grad_out * torch.sign(out)  # the ReLU's gate: out is 0.0 or positive
            bottom = passed * below
            top = passed - bottom  # x - x is +0.0, x - (+-0.0) is x: exact
            grad = grad_out.new_empty(ctx.shape)
            if w < width:
                grad[:, :, :, w:] = 0.0
            if h < height:
                grad[:, :, h:, :] = 0.0
            for row, half, right in ((0, top, right_top), (1, bottom, right_bottom)):
                to_right = half * right
                torch.add(to_right, 0.0, out=grad[:, :, row:h:2, 1:w:2])
                torch.add(half.sub_(to_right), 0.0, out=grad[:, :, row:h:2, 0:w:2])
            return grad

    return ReluMaxPool2


@functools.lru_cache(maxsize=None)
def _note_cnn_class() -> Any:
    """``nn.Sequential`` that runs each ReLU followed by a 2 x 2 max-pool as one
    :func:`relu_max_pool2` (the same layers, parameters and state-dict keys)."""
    import torch.nn as nn

    class NoteCNN(nn.Sequential):
        """The note detector's layers, the ReLU + max-pool pairs fused (bit for bit the same)."""

        def forward(self, x: Any) -> Any:
            layers = list(self)
            i = 0
            while i < len(layers):
                layer = layers[i]
                if (isinstance(layer, nn.ReLU) and i + 1 < len(layers)
                        and _plain_pool2(layers[i + 1]) and x.dim() == 4
                        and x.shape[2] >= 2 and x.shape[3] >= 2):
                    x = relu_max_pool2(x)
                    i += 2
                else:
                    x = layer(x)
                    i += 1
            return x

    return NoteCNN


def _plain_pool2(layer: Any) -> bool:
    """Whether ``layer`` is ``nn.MaxPool2d(2)`` (stride 2, no padding, dilation 1, floor)."""
    import torch.nn as nn

    def pair(v: Any) -> tuple[Any, Any]:
        return tuple(v) if isinstance(v, (tuple, list)) else (v, v)

    return (isinstance(layer, nn.MaxPool2d) and pair(layer.kernel_size) == (2, 2)
            and pair(layer.stride) == (2, 2) and pair(layer.padding) == (0, 0)
            and pair(layer.dilation) == (1, 1) and not layer.ceil_mode
            and not layer.return_indices)


def build_mlp(n_inputs: int) -> Any:
    """The intensity-estimator MLP, behind a standardisation of its inputs (see
    :func:`fit_standardizer`)."""
    import torch
    import torch.nn as nn

    class Standardize(nn.Module):
        """(x - mean) / std with the training set's statistics (saved with the weights)."""

        def __init__(self, n: int) -> None:
            super().__init__()
            self.register_buffer("mean", torch.zeros(n))
            self.register_buffer("std", torch.ones(n))

        def forward(self, x: Any) -> Any:
            return (x.flatten(1) - self.mean) / self.std

    return nn.Sequential(Standardize(n_inputs), nn.Linear(n_inputs, 32), nn.ReLU(),
                         nn.Linear(32, N_CLASSES))


def fit_standardizer(model: Any, x: np.ndarray) -> None:
    """Set the MLP's input standardisation from training inputs ``x`` (n x features)."""
    import torch

    flat = np.asarray(x, np.float64).reshape(len(x), -1)
    model[0].mean.copy_(torch.from_numpy(flat.mean(axis=0).astype(np.float32)))
    model[0].std.copy_(torch.from_numpy((flat.std(axis=0) + 1e-3).astype(np.float32)))


def train(model: Any, x: np.ndarray, y: np.ndarray, epochs: int, batch_size: int,
          learning_rate: float, seed: int) -> Any:
    """Adam + cross-entropy for ``epochs`` over (x, y), shuffled by ``seed``; returns the model."""
    import torch

    torch.manual_seed(seed)
    _reset(model, seed)
    gen = np.random.default_rng(seed)
    opt = Adam(list(model.parameters()), learning_rate)
    loss_fn = torch.nn.CrossEntropyLoss()
    xt = torch.from_numpy(np.ascontiguousarray(x, np.float32))
    yt = torch.from_numpy(np.asarray(y, np.int64))
    model.train()
    for _ in range(epochs):
        order = gen.permutation(len(x))
        for start in range(0, len(order), batch_size):
            idx = torch.from_numpy(order[start:start + batch_size])
            opt.zero_grad()
            loss = loss_fn(model(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
    model.eval()
    return model


class Adam:
    """``torch.optim.Adam(params, lr)`` (its defaults: betas 0.9/0.999, eps 1e-8, no weight
    decay) as the CPU single-tensor update of torch's ``torch.optim.adam._single_tensor_adam``,
    written out: the same in-place tensor operations in the same order, so bit for bit the same
    weights (``tests/test_piano_hand_speed.py``). The class ``torch.optim.Adam`` imports
    ``torch._dynamo`` when it is built and at every step's graph break (1-1.5 CPU s in a fresh
    process, most of a cold fit's imports), and the functional ``adam`` checks its arguments at
    every step (most of the MLP's step, a few hundred parameters); this needs neither."""

    BETA1, BETA2, EPS = 0.9, 0.999, 1e-8

    def __init__(self, params: list[Any], lr: float) -> None:
        self.params, self.lr = params, float(lr)
        self.state: dict[int, list[Any]] = {}  # parameter -> [steps, exp_avg, exp_avg_sq]

    def zero_grad(self) -> None:
        """Drop the gradients (``Optimizer.zero_grad``'s default ``set_to_none``)."""
        for p in self.params:
            p.grad = None

    def step(self) -> None:
        """One Adam update of every parameter that has a gradient."""
        import torch

        beta1, beta2, eps, lr = self.BETA1, self.BETA2, self.EPS, self.lr
        with torch.no_grad():  # as Adam.step (not differentiable)
            for i, p in enumerate(self.params):
                grad = p.grad
                if grad is None:
                    continue
                state = self.state.get(i)
                if state is None:  # as Adam._init_group starts a parameter's state
                    state = self.state[i] = [
                        0.0, torch.zeros_like(p, memory_format=torch.preserve_format),
                        torch.zeros_like(p, memory_format=torch.preserve_format)]
                state[0] += 1.0  # torch's float32 step tensor holds whole numbers exactly
                step, exp_avg, exp_avg_sq = state
                exp_avg.lerp_(grad, 1 - beta1)
                exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
                bias_correction1 = 1 - beta1 ** step
                bias_correction2 = 1 - beta2 ** step
                step_size = lr / bias_correction1
                bias_correction2_sqrt = bias_correction2 ** 0.5
                denom = (exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
                p.addcdiv_(exp_avg, denom, value=-step_size)


def weights(model: Any) -> dict[str, np.ndarray]:
    """The model's parameters and buffers as numpy arrays (to send between processes)."""
    return {k: v.detach().numpy().copy() for k, v in model.state_dict().items()}


def load_weights(model: Any, arrays: dict[str, np.ndarray]) -> Any:
    """Set the model's parameters and buffers from :func:`weights` (in evaluation mode)."""
    import torch

    model.load_state_dict({k: torch.from_numpy(v) for k, v in arrays.items()})
    model.eval()
    return model


def predict(model: Any, x: np.ndarray) -> np.ndarray:
    """Softmax class probabilities (n x 4)."""
    import torch

    with torch.no_grad():
        logits = model(torch.from_numpy(np.ascontiguousarray(x, np.float32)))
        return torch.softmax(logits, dim=1).numpy()


def _reset(model: Any, seed: int) -> None:
    import torch

    torch.manual_seed(seed)
    for layer in model.modules():
        if isinstance(layer, (torch.nn.Conv2d, torch.nn.Linear)):
            layer.reset_parameters()


def setup_torch() -> None:
    """Deterministic single-threaded torch (same seed, same weights, same metrics).

    The networks train on the CPU, whose convolution, pooling and linear kernels are
    deterministic single-threaded; ``torch.use_deterministic_algorithms`` (which imports
    ``torch._inductor``: 1-3 s) is only switched on where a GPU could be used. The trainings'
    :class:`Adam` needs no ``torch._dynamo`` (which ``torch.optim.Adam`` would import)."""
    import torch

    torch.set_num_threads(1)
    if torch.cuda.is_available() and not torch.are_deterministic_algorithms_enabled():
        torch.use_deterministic_algorithms(True)
