"""eval: failure detection, SR-B / SR-F, 3D and physical-plausibility metrics, noise model, reports."""
