"""The docstring examples of the package run and give what they show (doctest)."""

import doctest
import importlib
import pkgutil

import fipymodel

MODULES = ["fipymodel", *sorted(m.name for m in pkgutil.walk_packages(fipymodel.__path__,
                                                                        "fipymodel."))]


def test_docstring_examples(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    attempted, failed = 0, []
    for name in MODULES:
        result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
        attempted += result.attempted
        if result.failed:
            failed.append(f"{name}: {result.failed} of {result.attempted}")
    assert not failed, failed
    assert attempted >= 3          # the package docstring's example at least
