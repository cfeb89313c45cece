"""Benchmark the suite's speed and write docs/benchmarks.md.

The same as ``shapeservo bench``, with the same options (``--help`` lists them);
logic in baselines/cli/bench.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("bench"))
