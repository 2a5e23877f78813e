"""Planar n-link flexible arm (Kim & Lee): links as Euler–Bernoulli beams reduced to a few modes
in floating frames, equations of motion in the paper's partitioned form, forward simulation."""
