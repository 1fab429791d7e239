"""The two perception networks of paper 000 (Methods, "Structure of the ANN"), in torch.

* Note detector: conv(32) -> max-pool -> conv(64) -> max-pool -> dense(64, ReLU) -> dense(64, ReLU)
  -> softmax over the keys (the paper's four; one class per key of the ``keys`` config); 5 epochs.
  Each convolution's ReLU is applied after its pooling (the same numbers, see ``pooling.py``).
* Intensity estimator: dense(32, ReLU) -> 4-way softmax; 20 epochs.

Both: Adam, categorical cross-entropy (softmax is folded into the loss; :func:`predict` applies it).
torch is imported inside the functions (it is slow to import).
"""

from __future__ import annotations

from typing import Any

import numpy as np

N_CLASSES = 4


def build_cnn(n_bands: int, n_frames: int, channels: int = 1, n_classes: int = N_CLASSES) -> Any:
    """The note-detector CNN for inputs of shape (channels, n_bands, n_frames), one output per
    key (``n_classes``; the paper's four)."""
    import torch.nn as nn

    from musician_piano_hand.pooling import MaxPool2x2  # nn.MaxPool2d(2)'s numbers, faster

    h, w = n_bands, n_frames
    for _ in range(2):
        h, w = max(1, h // 2), max(1, w // 2)
    # each convolution's ReLU after its pooling: max and ReLU commute (both values and
    # gradients), and the ReLU then runs on a quarter of the numbers
    return nn.Sequential(
        nn.Conv2d(channels, 32, 3, padding=1), MaxPool2x2(), nn.ReLU(),
        nn.Conv2d(32, 64, 3, padding=1), MaxPool2x2(), nn.ReLU(),
        nn.Flatten(), nn.Linear(64 * h * w, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(),
        nn.Linear(64, n_classes))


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
