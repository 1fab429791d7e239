"""PPO's Adam in one pass over all parameters, computing exactly what torch's Adam computes.

A PPO update (Table III: 20 epochs x 10 minibatches) takes 200 optimiser steps over the 12
small tensors of the 64x64 actor-critic, 24 000 in the default run. torch's ``Adam.step`` on the
CPU runs its single-tensor loop: eight small tensor operations per parameter, about 100 per
step, each costing more in dispatch than in arithmetic. :class:`LeanAdam` is
``torch.optim.Adam`` (same constructor, ``param_groups``, ``state`` and ``state_dict``, so SB3
and the resumable checkpoint see no difference) whose parameters and moments live side by
side in three flat buffers (each parameter and each ``exp_avg`` / ``exp_avg_sq`` a view into
its buffer), so that, for the plain configuration PPO uses (one parameter group; no weight
decay, amsgrad, maximize, capturable, differentiable, foreach or fused; float learning rate and
betas), a step is Adam's element-wise arithmetic once over the buffers, with the same Python
scalars torch computes:

* ``step += 1`` on every parameter's step tensor;
* ``exp_avg.lerp_(grad, 1 - beta1)``, ``exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)``;
* ``denom = (exp_avg_sq.sqrt() / (1 - beta2 ** step) ** 0.5).add_(eps)`` and
  ``param.addcdiv_(exp_avg, denom, value=-lr / (1 - beta1 ** step))``.

Every operation is element-wise, so each element gets the same arithmetic as in torch's loop:
the same gradients give the same weights and moments, bit for bit (checked against torch's
Adam by ``tests/test_xylophone_psyonic_fastpath.py``, over many steps and through a PPO run).
Any other configuration, a parameter without a gradient, or parameters whose storage was
replaced since the buffers were laid out, go to torch's own step (on the same state). Optimiser
step hooks run once on the direct step (torch wraps :meth:`LeanAdam.step`) and twice on that
fallback (torch's Adam step is wrapped too); SB3's PPO registers none.
"""

from __future__ import annotations

from typing import Any

import torch


class LeanAdam(torch.optim.Adam):
    """``torch.optim.Adam`` stepped once over flat buffers (see the module docstring)."""

    @classmethod
    def like(cls, adam: torch.optim.Adam) -> "LeanAdam":
        """A LeanAdam over ``adam``'s parameters with its hyper-parameters (a fresh one: no
        state yet)."""
        if adam.state:
            raise ValueError("LeanAdam.like needs an optimiser that has not stepped yet")
        groups = [dict(g) for g in adam.param_groups]
        return cls(groups, **adam.defaults)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._layout: dict | None = None

    def _plain(self) -> bool:
        """True when the configuration is the one the direct step reproduces."""
        if len(self.param_groups) != 1:
            return False
        g = self.param_groups[0]
        return not (g["weight_decay"] != 0 or g["amsgrad"] or g["maximize"] or g["capturable"]
                    or g["differentiable"] or g["foreach"] or g["fused"]
                    or g.get("decoupled_weight_decay", False)
                    or type(g["lr"]) is not float or any(type(b) is not float for b in g["betas"]))

    def _lay_out(self) -> dict | None:
        """Move the parameters and their moments into flat buffers (views keep their shapes and
        values); None if they cannot be (mixed dtypes, not CPU, unequal step counts)."""
        params = list(self.param_groups[0]["params"])
        dtype = params[0].dtype
        if any(p.dtype != dtype or p.device.type != "cpu" or p.is_sparse or torch.is_complex(p)
               for p in params):
            return None
        scalar_dtype = torch.float64 if torch.get_default_dtype() == torch.float64 else torch.float32
        states = [self.state[p] for p in params]
        if any(s and set(s) != {"step", "exp_avg", "exp_avg_sq"} for s in states):
            return None
        steps = {float(s["step"]) for s in states if s}
        if len(steps) > 1 or (steps and not all(states)):
            return None
        sizes = [p.numel() for p in params]
        flat = {name: torch.zeros(sum(sizes), dtype=dtype) for name in ("param", "exp_avg", "exp_avg_sq")}
        offset = 0
        with torch.no_grad():
            for p, s, n in zip(params, states, sizes):
                views = {name: buf[offset:offset + n].view_as(p) for name, buf in flat.items()}
                views["param"].copy_(p)
                p.data = views["param"]
                if s:
                    views["exp_avg"].copy_(s["exp_avg"])
                    views["exp_avg_sq"].copy_(s["exp_avg_sq"])
                else:
                    s["step"] = torch.tensor(0.0, dtype=scalar_dtype)
                s["exp_avg"], s["exp_avg_sq"] = views["exp_avg"], views["exp_avg_sq"]
                offset += n
        return {"params": params, "flat": flat, "steps": [s["step"] for s in states],
                "pointers": self._pointers(params)}

    def _pointers(self, params: list) -> list:
        """Where each parameter lives now and which tensors hold its moments and step count."""
        state = self.state
        return [p.data_ptr() for p in params] + [
            t for p in params for t in (state[p]["exp_avg"], state[p]["exp_avg_sq"], state[p]["step"])]

    def _current_layout(self) -> dict | None:
        """The flat layout if it still holds (nothing replaced a parameter's or a moment's
        storage, e.g. ``load_state_dict``), laid out again otherwise."""
        layout = self._layout
        params = list(self.param_groups[0]["params"])
        if layout is None or layout["params"] != params or any(
                not self.state[p] for p in params) or not _same(self._pointers(params),
                                                                layout["pointers"]):
            layout = self._layout = self._lay_out()
        return layout

    def zero_grad(self, set_to_none: bool = True) -> None:
        """``Optimizer.zero_grad``: with ``set_to_none`` (SB3's call) every gradient is dropped
        directly; otherwise torch's own."""
        if not set_to_none:
            return super().zero_grad(set_to_none)
        for group in self.param_groups:
            for param in group["params"]:
                param.grad = None
        return None

    def step(self, closure: Any = None) -> Any:
        """One Adam step (torch's own unless the configuration is plain; see the module)."""
        if closure is not None or not self._plain():
            self._layout = None
            return super().step(closure)
        params = self.param_groups[0]["params"]
        grads = [p.grad for p in params]
        if any(g is None or g.is_sparse for g in grads):
            self._layout = None  # some step counters will not move: lay out again next time
            return super().step(closure)
        layout = self._current_layout()
        if layout is None:
            return super().step(closure)
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        lr, eps = group["lr"], group["eps"]
        flat = layout["flat"]
        with torch.no_grad():
            grad = torch.cat([g.reshape(-1) for g in grads])
            torch._foreach_add_(layout["steps"], 1)
            flat["exp_avg"].lerp_(grad, 1 - beta1)
            flat["exp_avg_sq"].mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            step = layout["steps"][0].item()
            bias_correction1 = 1 - beta1 ** step
            bias_correction2 = 1 - beta2 ** step
            step_size = lr / bias_correction1
            bias_correction2_sqrt = bias_correction2 ** 0.5
            denom = (flat["exp_avg_sq"].sqrt() / bias_correction2_sqrt).add_(eps)
            flat["param"].addcdiv_(flat["exp_avg"], denom, value=-step_size)
        return None


def _same(now: list, then: list) -> bool:
    """Equal data pointers (ints) and the very same tensor objects, element by element."""
    return len(now) == len(then) and all(a is b or (type(a) is int and a == b)
                                         for a, b in zip(now, then))
