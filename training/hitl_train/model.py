"""The thesis's goto-tag policy (§5.2.6) and its training: an MLP 8 → 16 → 8 → 3 with ELU
activations, mean-squared error on the human's sticks, Adam. Trained from scratch every time
(Algorithm 1 retrains a randomly initialised model on the aggregate human data).

Deterministic: the seed fixes the initial weights and the batch order, and one CPU thread keeps
the floating-point reductions in one order (it is also the fastest for a model this small, and
leaves the other core to the flow).
"""

import numpy as np
import torch
from torch import nn

from .errors import Stopped
from .settings import FitSettings

HIDDEN = (16, 8)


def mlp(inputs: int = 8, outputs: int = 3) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(inputs, HIDDEN[0]),
        nn.ELU(),
        nn.Linear(HIDDEN[0], HIDDEN[1]),
        nn.ELU(),
        nn.Linear(HIDDEN[1], outputs),
    )


def parameter_count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def fit(x: np.ndarray, y: np.ndarray, settings: FitSettings, progress=None, should_stop=None):
    """A freshly initialised MLP fitted to (x, y); returns it (in eval mode) and the final epoch's
    mean-squared error. ``progress(epoch, mse)`` is called on the first, every 50th and the last
    epoch; ``should_stop()`` before every epoch."""
    torch.set_num_threads(1)
    torch.manual_seed(settings.seed)
    net = mlp(x.shape[1], y.shape[1])
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.lr)
    loss_fn = nn.MSELoss()
    xt, yt = torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(np.ascontiguousarray(y))
    generator = torch.Generator().manual_seed(settings.seed)
    mse = float("nan")
    for epoch in range(1, settings.epochs + 1):
        if should_stop is not None and should_stop():
            raise Stopped()
        order = torch.randperm(len(xt), generator=generator)
        total = 0.0
        for start in range(0, len(xt), settings.batch):
            batch = order[start : start + settings.batch]
            optimiser.zero_grad()
            loss = loss_fn(net(xt[batch]), yt[batch])
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        mse = total / len(xt)
        if progress is not None and (epoch == 1 or epoch % 50 == 0 or epoch == settings.epochs):
            progress(epoch, mse)
    net.eval()
    return net, mse
