"""Evaluation of trained nets: the paper's tables, figures and published results."""
