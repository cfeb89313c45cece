"""Render each object at its start and at its goal (the README's gallery).

The same as ``shapeservo render``, with the same options (``--help`` lists them);
logic in baselines/cli/render.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("render"))
