"""The representation study: the reference controllers with each feature set on the same tasks.

The same as ``shapeservo representations``, with the same options (``--help`` lists them);
logic in baselines/cli/representations.py and baselines/representation_study.py.
"""

import sys

from baselines.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main("representations"))
