"""Synthetic captures with ground truth: the paper's CG benchmark and a capsule humanoid."""
