"""Numba cache freshness for a package whose kernels span several files (installed by hypoid.numerics).

Numba stamps a cached function with a hash of *its own* source file only, and links the jitted
functions it calls into the cached code.  So after an edit of ``equation.py`` alone, the cached
steppers in ``rk4.py`` would keep running the old equation.  The locators below stamp every
hypoid function with a hash of all the package's jitted sources instead: any change there
recompiles them all.
"""
from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(__file__).resolve().parent


#: Modules whose data numba freezes into compiled code without defining jitted functions.
FROZEN_DATA_MODULES = ("tableau.py", "layout.py", "solver_layout.py")


@functools.lru_cache(maxsize=1)
def package_stamp() -> str:
    """Hash of the sources that compiled code depends on: every module with jitted functions."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):  # every subpackage: the layers move, the stamp follows
        text = path.read_bytes()
        if b"njit" in text or path.name in FROZEN_DATA_MODULES:
            h.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
            h.update(text)
    return h.hexdigest()


class _PackageStamp:
    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.abspath(py_file).startswith(str(PACKAGE_DIR) + os.sep):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return package_stamp()


def install() -> None:
    """Put package-stamped variants in front of numba's own file-system locators (once)."""
    classes = caching.CacheImpl._locator_classes
    if any(issubclass(c, _PackageStamp) for c in classes):
        return
    bases = (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator)
    ours = [type(f"Hypoid{b.__name__}", (_PackageStamp, b), {}) for b in bases]
    classes[:0] = ours


install()
