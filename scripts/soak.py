"""The soak and fault run: long random and saturated rollouts of every id under every perturbation family.

The same as ``shapeservo soak``, with the same options (``--help`` lists them);
logic in baselines/cli/soak.py and baselines/soak.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("soak"))
