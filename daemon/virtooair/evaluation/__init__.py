"""Accuracy evaluations on held-out data (one module per evaluation, e.g. ``ik``)."""
