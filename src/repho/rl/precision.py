"""Matmul precision of the policy and value networks (``PPOConfig.precision``).

With ``bfloat16`` the hidden layers of actor and critic run under ``torch.autocast`` (bfloat16
inputs and weights, float32 accumulation), while the output layers, the action log-probabilities,
the losses, the optimiser state and the master weights stay float32. CPUs with AMX or
AVX512-BF16 (Intel Cooper Lake, Sapphire Rapids and later; AMD Zen 4 and later) compute such matmuls natively:
on the 2-core development machine (AMX) a forward pass of 256 observations through the ``cpu``
preset's [512, 256] MLP took 1.4 ms instead of 5.2 ms (one thread), an Adam step on 1024 samples
25 ms instead of 45 ms (two threads); docs/learning.md has the training runs. Elsewhere bfloat16 is
emulated and slower, which is why ``auto`` checks first.

The precision is a property of the machine as much as of the config: a run resumed on another
machine may switch (results then differ in the last bits, as with any change of hardware).
"""

from __future__ import annotations

import torch


def native_bf16(device: torch.device) -> bool:
    """True when ``device`` multiplies bfloat16 matrices in hardware (CUDA compute >= 8.0; a CPU
    with AMX-BF16 or AVX512-BF16)."""
    if device.type == "cuda":
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported(including_emulation=False))
    if device.type != "cpu":
        return False
    # the CPU feature flags torch's own kernel dispatch reads (private: absent = assume none)
    query = getattr(getattr(torch._C, "_cpu", None), "_get_cpu_capability", None)
    caps = query() if query is not None else {}
    return bool(caps.get("amx_bf16") or caps.get("avx512_bf16"))


def use_bf16(precision: str, device: torch.device) -> bool:
    """Whether the networks' hidden layers run in bfloat16 for ``precision`` on ``device``."""
    if precision == "auto":
        return native_bf16(device)
    return precision == "bfloat16"
