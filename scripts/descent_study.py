"""The descent study: does a Jacobian estimate point the law downhill? (issue #11)

The same as ``shapeservo descent``, with the same options (``--help`` lists them);
logic in baselines/cli/descent.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("descent"))
