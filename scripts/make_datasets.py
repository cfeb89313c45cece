"""Record the reference controllers' episodes as Minari datasets (shapeservo/<object>/<controller>-v0).

The same as ``shapeservo datasets``, with the same options (``--help`` lists them);
logic in baselines/cli/datasets.py and baselines/datasets.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("datasets"))
