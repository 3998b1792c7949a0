"""Exact and manufactured solutions the tests and studies compare with."""
