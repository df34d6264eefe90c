"""sim: batched simulation behind one small interface (CPU: MuJoCo + mujoco.rollout)."""
