"""Evaluation: rendered validation sequences, error metrics, the experiment protocol, statistics."""
