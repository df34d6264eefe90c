"""PPO configuration: Table S.3 exactly (:meth:`PPOConfig.paper`) and the same method on 2 cores
(:meth:`PPOConfig.cpu`).

Table S.3 gives gamma, lambda, entropy, Adam, the two learning rates, minibatch, horizon, the bounds
loss coefficient, the episode length and the epoch count. What it leaves out we take from
InterMimic's teacher config (RePHO builds on InterMimic; its rl_games yaml has the same horizon 32,
minibatch 16384 and bounds loss 10): clip 0.2, 6 mini-epochs, unclipped MSE value loss, advantage
normalisation, observation normalisation, no gradient clipping (``truncate_grads: False``), a
fixed Gaussian std with log-std -2.9, and a ReLU MLP [1024, 1024, 512] for both actor and critic
(``separate: True``). PhysHOI uses [1024, 512] with the same fixed std.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

from repho.errors import RephoError


LrSchedule = Literal["constant", "adaptive"]
Precision = Literal["float32", "bfloat16", "auto"]
PRECISIONS: tuple[str, ...] = ("float32", "bfloat16", "auto")
"""The values ``PPOConfig.precision`` accepts (resolved by :func:`repho.rl.precision.use_bf16`)."""


@dataclass(frozen=True)
class PPOConfig:
    """Hyper-parameters of PPO (S.5) and of the on-policy runner."""

    num_envs: int = 1024
    """Parallel environments E (Table S.3 does not list it; the task brief and InterMimic use 1024)."""
    horizon: int = 32
    """Steps H collected per env before each update (Table S.3: horizon length 32)."""
    minibatch_size: int = 16384
    """Samples per gradient step (Table S.3: 16384); the batch H x E must be a multiple of it."""
    mini_epochs: int = 6
    """Passes over each collected batch (InterMimic ``mini_epochs: 6``; not in Table S.3)."""
    max_epochs: int = 2000
    """Collect-then-update iterations (Table S.3: number of epochs 2000)."""
    max_episode_length: int = 300
    """Control steps after which an episode is truncated and bootstrapped (Table S.3: 300)."""
    gamma: float = 0.99
    """Discount factor (Table S.3: 0.99)."""
    gae_lambda: float = 0.95
    """GAE lambda (Table S.3: 0.95)."""
    clip_epsilon: float = 0.2
    """PPO ratio clip epsilon of the S.5 surrogate (InterMimic ``e_clip: 0.2``; S.5: "a small constant")."""
    entropy_coef: float = 0.0
    """Entropy regularisation coefficient (Table S.3: 0.0)."""
    bounds_loss_coef: float = 10.0
    """Action-bounds loss coefficient (Table S.3: 10)."""
    bounds_soft_limit: float = 1.1
    """|mean action| above which the bounds loss starts (rl_games / InterMimic soft bound 1.1)."""
    actor_lr: float = 2e-5
    """Adam learning rate of the actor (Table S.3: 2e-5)."""
    critic_lr: float = 1e-4
    """Adam learning rate of the critic, a separate Adam optimiser (Table S.3: 1e-4)."""
    lr_schedule: LrSchedule = "constant"
    """``constant``: the Table S.3 rates throughout (InterMimic); ``adaptive``: after every minibatch
    the actor's rate is divided by 1.5 when the exact Gaussian KL to the collecting policy exceeds
    2 x ``desired_kl`` and multiplied by 1.5 when it is below half of it (rl_games / rsl_rl), within
    ``lr_bounds``. The critic keeps ``critic_lr``. The current rate lives in the optimiser state, so
    checkpoints carry it."""
    desired_kl: float = 0.01
    """Target KL per minibatch of the ``adaptive`` schedule (rsl_rl 0.01; rl_games ``kl_threshold`` 0.008)."""
    lr_bounds: tuple[float, float] = (1e-6, 1e-3)
    """Lowest and highest actor rate the ``adaptive`` schedule may reach."""
    value_loss_coef: float = 5.0
    """Scale of the MSE value loss (InterMimic ``critic_coef: 5``; with its own Adam it barely matters)."""
    max_grad_norm: float | None = None
    """Global gradient-norm clip per optimiser; None = no clipping (InterMimic ``truncate_grads: False``)."""
    normalize_advantages: bool = True
    """Standardise advantages over the whole batch before the update (InterMimic ``normalize_advantage``)."""
    normalize_observations: bool = True
    """Running mean/std observation normaliser (InterMimic ``normalize_input: True``)."""
    obs_clip: float = 5.0
    """Normalised observations are clipped to [-obs_clip, obs_clip] (rl_games' running mean/std)."""
    critic_warmup_epochs: int = 0
    """Epochs at the start of a run (counted in epochs done, so a resume continues the count) whose
    PPO updates step only the critic: the actor, its Adam state and its adaptive rate are left
    untouched and the observation normaliser is frozen, so the policy collecting those epochs is
    exactly the one the run started from. Not in the paper (S.5 starts PPO from pi_pre with no
    such phase; InterMimic has none). Meant for ``--init`` from a cloned policy (issue #15): its
    critic was fitted to one demonstration's returns, so the first advantages off the
    demonstration are partly critic error, and unwarmed updates move the cloned actor on them.
    0 in both presets: on the built-in example 10 warm-up epochs let the critic settle (explained
    variance 0.2-0.6 -> 0.85-0.92) but changed neither the episode length reached nor the first
    actor update's KL, which the Table S.3 bounds loss dominates (docs/learning.md, "PPO
    fine-tuning from the cloned policy"). 0 = no warm-up."""
    freeze_normalizer: bool = False
    """Never update the observation normaliser's statistics after the start: a run started with
    ``--init`` keeps the statistics the policy was trained with (a cloned policy's are those of its
    demonstration pairs, count ~60, which the first 2,048-step epoch would otherwise replace). From
    scratch this keeps the identity statistics (no normalisation but the clip)."""
    actor_hidden: tuple[int, ...] = (1024, 1024, 512)
    """Hidden sizes of the actor mean MLP (InterMimic [1024, 1024, 512]; PhysHOI [1024, 512])."""
    critic_hidden: tuple[int, ...] = (1024, 1024, 512)
    """Hidden sizes of the critic MLP (separate network, same sizes as the actor in InterMimic)."""
    activation: str = "relu"
    """Hidden activation: ``relu``, ``elu`` or ``tanh`` (InterMimic: relu)."""
    learn_std: bool = False
    """False = fixed action std (InterMimic/PhysHOI ``fixed_sigma``, ``learn_sigma: False``)."""
    init_log_std: float = -2.9
    """Log of the action std (InterMimic ``sigma_init: -2.9``, std = 0.055 in normalised action units)."""
    actor_output_gain: float = 1.0
    """Factor on the initial weights and bias of the actor's last layer. 1 = PyTorch's default init
    (rl_games ``mu_init: default``, InterMimic); a small value starts the policy mean near 0, which
    with relative actions means "play the reference" (brax / SB3 use 0.01 for the same reason)."""
    precision: Precision = "float32"
    """Matmul precision of the actor's and critic's hidden layers: ``float32`` (InterMimic's
    rl_games ``mixed_precision: False``), ``bfloat16`` (autocast; output layers, log-probabilities,
    losses and optimiser stay float32; :mod:`repho.rl.precision`) or ``auto`` (bfloat16 where the
    device has it in hardware, else float32). The resolved value is in ``result.json``."""
    checkpoint_every: int = 100
    """Epochs between periodic checkpoints (InterMimic ``save_frequency: 100``)."""
    seed: int = 0
    """Seed of torch, numpy and python RNGs for one run."""
    device: str = "cpu"
    """Torch device of the networks and rollout tensors (``cpu`` or ``cuda``)."""

    def __post_init__(self) -> None:
        batch = self.num_envs * self.horizon
        if batch % self.minibatch_size != 0:
            raise RephoError(
                f"config: rl.minibatch_size: {self.minibatch_size} does not divide num_envs x horizon = {batch}"
            )
        if self.lr_schedule not in ("constant", "adaptive"):
            raise RephoError(f"config: rl.lr_schedule: unknown {self.lr_schedule!r} (constant, adaptive)")
        if not 0 < self.lr_bounds[0] <= self.lr_bounds[1]:
            raise RephoError(f"config: rl.lr_bounds: need 0 < low <= high, got {self.lr_bounds}")
        if self.precision not in PRECISIONS:
            raise RephoError(f"config: rl.precision: unknown {self.precision!r} ({', '.join(PRECISIONS)})")
        if self.activation not in ("relu", "elu", "tanh"):
            raise RephoError(f"config: rl.activation: unknown {self.activation!r} (relu, elu, tanh)")
        if self.critic_warmup_epochs < 0:
            raise RephoError(f"config: rl.critic_warmup_epochs: {self.critic_warmup_epochs} is negative")

    @classmethod
    def paper(cls) -> PPOConfig:
        """Table S.3 exactly (the field defaults)."""
        return cls()

    @classmethod
    def cpu(cls) -> PPOConfig:
        """The same method on 2 CPU cores; every change from :meth:`paper` has its reason beside it."""
        return replace(
            cls.paper(),
            # 2 cores step ~3,000 humanoid control steps/s; the recovery runs two policies (forward and
            # backward), so 64 envs each keep one epoch of both at ~1.5 s of physics.
            num_envs=64,
            # keeps the paper's 2 minibatches per mini-epoch (1024 x 32 / 16384 = 64 x 32 / 1024).
            minibatch_size=1024,
            # the [1024, 1024, 512] MLP costs ~4x the update time of [512, 256] on CPU, and the single
            # sequence a policy overfits needs far less capacity (PhysHOI already halves InterMimic's net).
            actor_hidden=(512, 256),
            critic_hidden=(512, 256),
            # 16x fewer samples per epoch, so an epoch is short; checkpoint twice as often.
            checkpoint_every=50,
            # with 153 action dims, a fixed std of 0.055 and a 2,527-wide input, the Table S.3 rate
            # gave KL 1-90 per epoch and 70-85 % of samples clipped (built-in example, 20 min run):
            # updates the clip mostly throws away. The KL-adaptive rate (start 2e-5) holds the KL
            # near desired_kl. 0.03 rather than rsl_rl's 0.01: on one collected batch, the surrogate
            # gain on held-out envs was 0.0033 per update at KL 0.019 and 0.0088 at KL 0.043.
            lr_schedule="adaptive",
            desired_kl=0.03,
            # start as "play the reference" (relative actions): mean reward 0.27 instead of 0.22 at
            # epoch 1 on the built-in example.
            actor_output_gain=0.01,
            # bfloat16 hidden layers where the CPU has AMX / AVX512-BF16 (repho.rl.precision): on
            # the 2-core machine (AMX) an Adam step 45 -> 25 ms, 28 % more epochs per minute on sub8
            # with the same learning per epoch (docs/learning.md); float32 elsewhere.
            precision="auto",
        )


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning of the sampling tracker's demonstrations (:mod:`repho.rl.bc`), the warm
    start ``repho pretrain`` gives PPO. Not in the paper: its pi_pre is an InterMimic policy
    pre-trained on many sequences, which repho does not have."""

    epochs: int = 300
    """Passes over the training pairs."""
    batch_size: int = 256
    """Pairs per Adam step (the last step of an epoch takes the remainder)."""
    lr: float = 1e-3
    """Adam learning rate of the actor (MSE of its action mean to the demonstrated action)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (MSE to the discounted returns of the demonstration)."""
    held_out: float = 0.1
    """Share of the pairs (chosen at random, seeded) kept out of training to measure the action
    error on; at least one pair each side when there are two or more."""
    bootstrap_steps: int = 10
    """The return after a demonstration's last step is the mean reward of its last this-many steps
    over (1 - gamma): the tracker's states are alive there (a truncation, as PPO bootstraps one)."""
    seed: int = 0
    """Seed of the held-out split and of the minibatch order."""

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.batch_size < 1 or self.bootstrap_steps < 1:
            raise RephoError("config: bc: epochs must be >= 0, batch_size and bootstrap_steps >= 1")
        if not 0.0 <= self.held_out < 1.0:
            raise RephoError(f"config: bc.held_out: {self.held_out} is not in [0, 1)")
        if self.lr <= 0 or self.critic_lr <= 0:
            raise RephoError("config: bc: learning rates must be > 0")

    @classmethod
    def paper(cls) -> BCConfig:
        """The defaults (the paper has no behaviour cloning to copy)."""
        return cls()

    @classmethod
    def cpu(cls) -> BCConfig:
        """The same: cloning a few hundred pairs takes seconds on 2 cores."""
        return cls()


@dataclass(frozen=True)
class DAggerConfig:
    """One DAgger round (:mod:`repho.rl.dagger`): the cloned policy is rolled out, the states it
    visits are labelled by a short sampling-tracker search from each, and the policy is cloned
    again on the demonstrations plus those pairs (Ross et al., AISTATS 2011)."""

    max_steps: int = 300
    """Control steps of the policy's rollout at most (it also stops at an S.6 failure or the end)."""
    label_every: int = 1
    """Label every this-many visited states (1: all)."""
    search_frames: int = 3
    """Frames the labelling search tracks from a visited state (its first PD target is the label;
    the rest only makes the search look past one step). 3 = one window of the default tracker."""
    seed: int = 0
    """Seed of the labelling searches (search k uses seed + k)."""
    centre_on_policy: bool = False
    """Draw each labelling search's first window around the policy's own action at that state
    (:func:`repho.rl.dagger.policy_plan`), so a label is a correction of it; False draws around the
    reference's targets, as the demonstrations' search did (docs/learning.md measures both)."""

    def __post_init__(self) -> None:
        if self.max_steps < 1 or self.label_every < 1 or self.search_frames < 1:
            raise RephoError("config: dagger: max_steps, label_every and search_frames must be >= 1")

    @classmethod
    def paper(cls) -> DAggerConfig:
        """The defaults (the paper has no DAgger: its pi_pre comes pre-trained)."""
        return cls()

    @classmethod
    def cpu(cls) -> DAggerConfig:
        """The same: a label costs one window of the search (~7,000 candidate control steps with
        the cpu tracker, ~2-3 s on 2 cores)."""
        return cls()
