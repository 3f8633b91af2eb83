"""Training settings, apart from the model so the command line can check its options (and report
bad input) without importing PyTorch, which takes seconds."""

from dataclasses import dataclass


@dataclass
class FitSettings:
    """train.py's settings, which made the shipped policy (50/50 on the evaluation starts)."""

    epochs: int = 400
    lr: float = 3e-3
    batch: int = 256
    seed: int = 0
