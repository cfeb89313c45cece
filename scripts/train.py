"""Train an RL baseline (PPO, SAC, TD3, SAC+HER, TQC+HER) on one object; logic in baselines.rl.training.

The same as ``shapeservo train``, with the same options (``--help`` lists them);
logic in baselines/cli/train.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("train"))
