"""Keyframe channels, rotation channels, clips and the per-instance sampler."""
