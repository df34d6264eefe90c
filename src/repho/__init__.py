"""repho: physically plausible human-object interaction recovery (RePHO, CVPR 2026) on MuJoCo."""

__version__ = "0.1.0"
