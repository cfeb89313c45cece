"""Score the reference controllers and the oracles on the suite and write the tables and figures (the main job).

The same as ``shapeservo evaluate``, with the same options (``--help`` lists them);
logic in baselines/cli/evaluate.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("evaluate"))
