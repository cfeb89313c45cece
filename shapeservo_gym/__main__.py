"""``python -m shapeservo_gym COMMAND ...``: the ``shapeservo`` command line (:mod:`shapeservo_gym.cli`)."""

from __future__ import annotations

import sys

from shapeservo_gym.cli import main

if __name__ == "__main__":
    sys.exit(main())
