"""Score trained RL agents beside the reference controllers; write tables, learning curves and docs/rl.md.

The same as ``shapeservo report``, with the same options (``--help`` lists them);
logic in baselines/cli/report.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("report"))
