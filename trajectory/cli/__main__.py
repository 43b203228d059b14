"""``python -m trajectory.cli`` runs the ``hermite`` command line."""

from __future__ import annotations

import sys

from trajectory.cli import main

if __name__ == "__main__":
    sys.exit(main())
