"""Finite-volume operators FiPy lacks: the one home of FiPy's private mesh API."""
