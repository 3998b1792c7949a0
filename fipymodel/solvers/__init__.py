"""Solvers that work on whatever balances a model holds: Newton, SIMPLE, transient, continuation."""
