"""Simulation primitives: pure, batched tensor functions with no dependency on the training app."""
