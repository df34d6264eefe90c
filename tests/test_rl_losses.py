"""PPO loss terms on tiny tensors with hand-computed values."""

import math

import torch

from repho.rl.losses import adapted_lr, bounds_loss, clipped_surrogate_loss, gaussian_kl, value_loss
from repho.rl.networks import gaussian_log_prob


def test_bounds_loss_zero_inside_positive_outside():
    inside = torch.tensor([[0.0, 1.1, -1.1], [0.5, -0.3, 1.0]])
    assert float(bounds_loss(inside, 1.1)) == 0.0
    outside = torch.tensor([[1.6, 0.0], [0.0, -2.1]])
    # row 0: (1.6-1.1)^2 = 0.25; row 1: (-2.1+1.1)^2 = 1.0; mean over rows = 0.625
    torch.testing.assert_close(bounds_loss(outside, 1.1), torch.tensor(0.625))


def test_clipped_surrogate_hand_values():
    eps = 0.2
    old = torch.zeros(3)
    new = torch.log(torch.tensor([1.5, 0.5, 1.1]))
    adv = torch.tensor([1.0, -2.0, 3.0])
    # r=1.5, A=1: min(1.5, 1.2)=1.2; r=0.5, A=-2: min(-1.0, -1.6)=-1.6; r=1.1, A=3: 3.3
    expected = -(1.2 - 1.6 + 3.3) / 3
    torch.testing.assert_close(clipped_surrogate_loss(new, old, adv, eps), torch.tensor(expected))


def test_clipped_surrogate_gradient_zero_when_clipped():
    new = torch.log(torch.tensor([1.5])).requires_grad_(True)
    clipped_surrogate_loss(new, torch.zeros(1), torch.tensor([1.0]), 0.2).backward()
    assert float(new.grad) == 0.0


def test_value_loss_hand_value():
    torch.testing.assert_close(value_loss(torch.tensor([1.0, 3.0]), torch.tensor([0.0, 1.0])), torch.tensor(2.5))


def test_gaussian_kl_matches_torch_and_hand_value():
    old_mean, mean = torch.tensor([[0.2, -1.0], [0.0, 0.5]]), torch.tensor([[0.3, -0.8], [0.1, 0.4]])
    old_ls, ls = torch.tensor([-0.5, 0.3]).expand(2, 2), torch.tensor([-0.4, 0.1]).expand(2, 2)
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(old_mean, old_ls.exp()), torch.distributions.Normal(mean, ls.exp())
    ).sum(-1).mean()
    torch.testing.assert_close(gaussian_kl(old_mean, old_ls, mean, ls), ref)
    # equal std: KL = (mu_old - mu)^2 / (2 s^2); s = 0.1, shift 0.1 in one dim -> 0.5
    s = torch.full((1, 3), math.log(0.1))
    torch.testing.assert_close(gaussian_kl(torch.zeros(1, 3), s, torch.tensor([[0.1, 0.0, 0.0]]), s),
                               torch.tensor(0.5))
    assert float(gaussian_kl(old_mean, old_ls, old_mean, old_ls)) == 0.0


def test_adapted_lr_steps_by_1_5_within_bounds():
    assert adapted_lr(1e-4, kl=0.05, desired_kl=0.01, bounds=(1e-6, 1e-3)) == 1e-4 / 1.5
    assert adapted_lr(1e-4, kl=0.001, desired_kl=0.01, bounds=(1e-6, 1e-3)) == 1e-4 * 1.5
    assert adapted_lr(1e-4, kl=0.01, desired_kl=0.01, bounds=(1e-6, 1e-3)) == 1e-4
    assert adapted_lr(9e-4, kl=0.0, desired_kl=0.01, bounds=(1e-6, 1e-3)) == 1e-3
    assert adapted_lr(1.2e-6, kl=1.0, desired_kl=0.01, bounds=(1e-6, 1e-3)) == 1e-6


def test_gaussian_log_prob_matches_torch_normal():
    mean = torch.tensor([[0.2, -1.0]])
    log_std = torch.tensor([[-0.5, 0.3]])
    x = torch.tensor([[0.0, 0.5]])
    ref = torch.distributions.Normal(mean, log_std.exp()).log_prob(x).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(mean, log_std, x), ref)


def test_explained_variance():
    from repho.rl.ppo import explained_variance
    r = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert explained_variance(r, r) == 1.0
    assert abs(explained_variance(torch.full((4,), 2.5), r)) < 1e-6  # a constant explains nothing
    assert explained_variance(-r, r) < 0.0
    assert math.isnan(explained_variance(r, torch.ones(4)))
