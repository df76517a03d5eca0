"""The ``hypoid`` command line (``hypoid --help``)."""
from hypoid.cli.main import main

__all__ = ["main"]
