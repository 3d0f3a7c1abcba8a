"""Stability of the sampled loop: the exact linear analysis, a scenario's report, validation."""
