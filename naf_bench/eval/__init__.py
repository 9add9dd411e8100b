"""Evaluation: trials, metrics, result tables and figures."""
