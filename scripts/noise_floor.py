"""Measure the feature noise floor at rest, image path, per object (README table).

The same as ``shapeservo noise-floor``, with the same options (``--help`` lists them);
logic in baselines/cli/noise_floor.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("noise-floor"))
