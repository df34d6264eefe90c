"""task: the tracking environment: references, observations, rewards (Eq. 1-15), terminations (S.6)."""
