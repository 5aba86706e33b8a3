"""Baselines the decode benchmark measures the QP decoder against."""
