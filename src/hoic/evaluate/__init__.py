"""Evaluation: metrics, reports and plots of sequences and refinements."""
