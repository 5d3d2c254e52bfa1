"""``python -m find_gcp`` is the ``find-gcp`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
