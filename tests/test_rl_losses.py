"""PPO loss terms on tiny tensors with hand-computed values."""

import math

import torch

from repho.rl.losses import approx_kl, bounds_loss, clipped_surrogate_loss, value_loss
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


def test_value_loss_and_kl():
    torch.testing.assert_close(value_loss(torch.tensor([1.0, 3.0]), torch.tensor([0.0, 1.0])), torch.tensor(2.5))
    x = torch.tensor([0.1, -0.4])
    assert float(approx_kl(x, x)) == 0.0
    # log r = ln 2: (2 - 1) - ln 2
    torch.testing.assert_close(approx_kl(torch.tensor([math.log(2.0)]), torch.zeros(1)),
                               torch.tensor(1.0 - math.log(2.0)))


def test_gaussian_log_prob_matches_torch_normal():
    mean = torch.tensor([[0.2, -1.0]])
    log_std = torch.tensor([[-0.5, 0.3]])
    x = torch.tensor([[0.0, 0.5]])
    ref = torch.distributions.Normal(mean, log_std.exp()).log_prob(x).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(mean, log_std, x), ref)
