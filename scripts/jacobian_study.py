"""Jacobian estimation study (paper Sect. VI-B, Fig. 3/9): T1, ||e2|| and error to the oracle.

The same as ``shapeservo jacobian``, with the same options (``--help`` lists them);
logic in baselines/cli/jacobian.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("jacobian"))
