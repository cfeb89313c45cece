"""Behaviour cloning on the controllers' Minari datasets, and demonstration-seeded SAC+HER (docs/bc.md).

The same as ``shapeservo bc``, with the same options (``--help`` lists them);
logic in baselines/cli/bc.py, baselines/rl/bc.py and baselines/rl/demos.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("bc"))
