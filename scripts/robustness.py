"""The robustness study: the reference controllers under each perturbation family and level.

The same as ``shapeservo robustness``, with the same options (``--help`` lists them);
logic in baselines/cli/robustness.py and baselines/robustness_study.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("robustness"))
