"""Build the API reference of fipymodel from its docstrings (numpydoc) with pdoc.

    pip install -e '.[docs]'
    python docs/build_api.py [OUT_DIR]        # default docs/api; open OUT_DIR/index.html

Every module of the package gets a page (found with pkgutil, so a new module
needs no entry here).  About 10 s.
"""

from __future__ import annotations

import os
import pathlib
import pkgutil
import sys


def modules() -> list[str]:
    """fipymodel and its subpackages and modules (pdoc walks into each subpackage;
    the package itself it does not, because its ``__all__`` lists no modules)."""
    import fipymodel
    return ["fipymodel", *sorted(m.name for m in pkgutil.iter_modules(fipymodel.__path__,
                                                                      "fipymodel."))]


def build(out: pathlib.Path) -> pathlib.Path:
    """Write the HTML pages to ``out``; return its index page."""
    os.environ.setdefault("PDOC_ALLOW_EXEC", "1")   # FiPy probes its platform when imported
    import pdoc
    import pdoc.render
    pdoc.render.configure(docformat="numpy")
    pdoc.pdoc(*modules(), output_directory=out)
    return out / "index.html"


if __name__ == "__main__":
    target = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent / "api")
    print(f"written {build(target)}")
