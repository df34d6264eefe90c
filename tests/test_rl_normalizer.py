"""Running normaliser: statistics equal those of all data seen; state survives a state_dict."""

import torch

from repho.rl.normalizer import RunningNormalizer


def test_running_stats_match_full_batch():
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(7, 3, generator=gen) * 2 + 1
    b = torch.randn(13, 3, generator=gen) - 4
    norm = RunningNormalizer(3, clip=100.0)
    norm.update(a)
    norm.update(b)
    full = torch.cat([a, b]).double()
    torch.testing.assert_close(norm.mean, full.mean(0), atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(norm.var, full.var(0, unbiased=False), atol=1e-6, rtol=1e-6)
    y = norm(full.float())
    torch.testing.assert_close(y.mean(0), torch.zeros(3), atol=1e-5, rtol=0)


def test_clip_and_state_dict_round_trip():
    norm = RunningNormalizer(2, clip=5.0)
    norm.update(torch.tensor([[0.0, 0.0], [2.0, 2.0]]))  # mean 1, var 1
    torch.testing.assert_close(norm(torch.tensor([[3.0, 100.0]])), torch.tensor([[2.0, 5.0]]), atol=1e-4, rtol=0)
    other = RunningNormalizer(2, clip=5.0)
    other.load_state_dict(norm.state_dict())
    assert float(other.count) == 2.0
    torch.testing.assert_close(other.mean, norm.mean)
