"""The ``shapeservo`` command (``[project.scripts]``) and ``python -m shapeservo_gym``.

The subcommands live in :mod:`baselines.cli` (they run the reference controllers, the RL baselines and the
reports); this module imports it only when the command runs, so ``import shapeservo_gym`` never imports
``baselines``.
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``shapeservo`` with ``argv`` (default: the process's arguments); return the exit code."""
    from baselines.cli import main as cli_main

    return cli_main(argv)


__all__ = ["main"]
