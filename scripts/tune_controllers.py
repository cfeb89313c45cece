"""Score controller settings on the *tuning* tasks (seeds 2000+), never the reporting ones (1000+).

The same as ``shapeservo tune``, with the same options (``--help`` lists them);
logic in baselines/cli/tune.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("tune"))
