"""Shared training utilities: seeding, device choice, early stopping, progress."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import torch


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    """torch's global generator seeded with ``seed`` inside the block and restored after it.

    Weight initialisation, dropout and ``CVAE.forward``'s reparameterisation noise draw from
    that generator (none takes a generator argument), so training seeds it for
    reproducibility, and restores it so that a caller's random state is left as it was. The
    numpy draws of training use their own seeded ``np.random.Generator``.
    """
    devices = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


def pick_device(name: str = "auto") -> torch.device:
    """The training device: "auto" is CUDA when torch sees a GPU, else the CPU; "cpu"; "cuda"
    or "cuda:N". The networks are moved to the CPU before they are saved, so the model files
    are the same format whichever trained them.

    Raises:
        ValueError: an unknown name, or CUDA asked for where torch sees no GPU.
    """
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as exc:
        raise ValueError(f"unknown device {name!r}: auto, cpu, cuda or cuda:N") from exc
    if device.type not in ("cpu", "cuda"):
        raise ValueError(f"unknown device {name!r}: auto, cpu, cuda or cuda:N")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device {name!r} asked for, but torch sees no CUDA GPU (use auto or cpu)"
        )
    return device


@dataclass
class EarlyStopping:
    """Keeps the best state by a validation metric (lower is better) and says when to stop."""

    patience: int
    best: float = float("inf")
    best_state: dict | None = None
    best_step: int = 0
    bad_checks: int = 0
    history: list[tuple[int, float]] = field(default_factory=list)

    def update(self, step: int, metric: float, model: torch.nn.Module) -> bool:
        """Record a validation result; returns True when training should stop."""
        self.history.append((step, metric))
        if metric < self.best:
            self.best, self.best_step, self.bad_checks = metric, step, 0
            self.best_state = copy.deepcopy(model.state_dict())
        else:
            self.bad_checks += 1
        return self.bad_checks >= self.patience

    def restore(self, model: torch.nn.Module) -> None:
        if self.best_state is not None:
            model.load_state_dict(self.best_state)
