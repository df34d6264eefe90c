"""Policy action -> hinge PD targets (:class:`repho.task.config.ActionConfig`), a pure function.

``absolute``: target = scale * clip(a); ``relative``: target = next reference hinges + scale * clip(a);
with ``action_dim`` 63 (``fingers = reference``) the 90 finger targets are the next reference hinges.

Precision: float64 actions are mapped in float64, every other dtype in float32 (what a policy
gives). The float64 path exists so that PD targets computed elsewhere in float64 (the sampling
tracker's, :mod:`repho.rl.demonstrations`) can be given to :class:`repho.task.env.TrackingEnv` as
actions and reproduce the tracker's states bit-exactly: a float32 target differs from the
tracker's by up to half a float32 ulp (~1e-7 rad), and contact dynamics amplify that.
"""

from __future__ import annotations

import torch

from repho.task.config import ActionConfig

ACTION_DIM = 153
"""51 joints x 3 hinges, SMPL-H order (docs/architecture.md, Actuators)."""


def pd_targets(actions: torch.Tensor, next_hinges: torch.Tensor | None, cfg: ActionConfig) -> torch.Tensor:
    """(E, 153) PD targets of ``actions (E, A)`` (A = 153, or 63 with the fingers following the
    reference), ``next_hinges (E, 153)`` the reference hinge angles of the frame the step reaches
    (may be None for absolute 153-D actions, which do not use it). float64 actions give float64 targets, others float32."""
    dtype = torch.float64 if actions.dtype == torch.float64 else torch.float32
    a = actions.to(dtype).clamp(-cfg.clip, cfg.clip)
    targets = cfg.scale * a
    action_dim = actions.shape[-1]
    if cfg.mode == "absolute" and action_dim == ACTION_DIM:
        return targets
    if next_hinges is None:
        raise ValueError(f"pd_targets: {cfg.mode} {action_dim}-D actions need the next reference hinges")
    ref = next_hinges.to(dtype)
    if cfg.mode == "relative":
        targets = targets + ref[:, :action_dim]
    if action_dim == ACTION_DIM:
        return targets
    return torch.cat([targets, ref[:, action_dim:]], dim=1)  # fingers follow the reference
