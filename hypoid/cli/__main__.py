"""``python -m hypoid.cli``: the same as the ``hypoid`` command."""
import sys

from hypoid.cli.main import main

sys.exit(main())
