"""recovery: the paper's buffers, adaptive sampling and dual propagation (S.3, Algorithms 1-3)."""
