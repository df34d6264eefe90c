"""Running mean / std observation normaliser (InterMimic/rl_games ``normalize_input``).

Statistics are merged batch by batch with the parallel-variance formula (Chan et al.), kept in
float64 buffers so they are saved in the module's ``state_dict`` (and so in checkpoints). Batch
moments and the normalisation itself run in float32: observations are ~2,500 wide and this runs
every env step, where float64 element-wise work cost ~10x more on CPU.
"""

from __future__ import annotations

import torch
from torch import nn


class RunningNormalizer(nn.Module):
    """``normalize(x) = clip((x - mean) / sqrt(var + eps), -clip, clip)`` with running statistics."""

    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-5) -> None:
        super().__init__()
        self.clip = clip
        self.eps = eps
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch ``x (N, dim)`` into the running statistics."""
        n = float(x.shape[0])
        if n == 0:
            return
        x = x.to(torch.float32)
        mean32 = x.mean(dim=0)
        # two plain passes: torch.var_mean over dim 0 of a (256, 2527) batch took 9.4 ms on one
        # CPU thread, this 1.1 ms (same two-pass formula, so equally stable)
        batch_var = (x - mean32).square().mean(dim=0).to(torch.float64)
        batch_mean = mean32.to(torch.float64)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * (n / total)
        m2 = self.var * self.count + batch_var * n + delta.square() * (self.count * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised ``x (N, dim)`` in x's dtype (identity statistics before the first update)."""
        inv_std = torch.rsqrt(self.var + self.eps).to(torch.float32)
        y = (x.to(torch.float32) - self.mean.to(torch.float32)) * inv_std
        return y.clamp(-self.clip, self.clip).to(x.dtype)
