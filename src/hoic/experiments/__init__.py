"""Experiments that reproduce and extend the paper's results on the benchmark."""
