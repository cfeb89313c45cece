"""Run the RL study of docs/rl.md: every (algorithm, object, seed) run of scripts/train.py, a few at a time.

The same as ``shapeservo study``, with the same options (``--help`` lists them);
logic in baselines/cli/study.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("study"))
