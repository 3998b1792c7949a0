"""Constitutive laws as objects: a value and the derivatives the Newton Jacobian needs."""
