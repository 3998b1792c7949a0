"""fipymodel's version, in a module of its own: output and verification modules read it
here without importing the package root (``fipymodel/__init__.py``, which imports them)."""

__version__ = "0.1.0"

__all__ = ["__version__"]
