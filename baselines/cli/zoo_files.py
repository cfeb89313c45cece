r"""Write the rl-baselines3-zoo hyperparameter files from baselines/rl/hyperparams.py (the one source).

    shapeservo zoo-files                       # -> baselines/rl/zoo/<algo>.yml, one per algorithm
    shapeservo zoo-files --check               # exit 1 (and show the diff) if the committed files are stale
    python -m rl_zoo3.train --algo tqc --env ShapeServo/ElasticCable-v1 --gym-packages shapeservo_gym \\
        --conf-file baselines/rl/zoo/tqc_her.yml

Each file is named after the project's algorithm; the zoo's ``--algo`` is sac for sac_her.yml and tqc for
tqc_her.yml. What the files hold and how the zoo's runs differ from ``shapeservo train``: baselines/rl/zoo.py.
Training with them needs the ``zoo`` extra; writing them, the ``rl`` extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from baselines.cli import options
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.zoo import ZOO_ALGOS, ZOO_DIR, stale_zoo_files, write_zoo_files


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo zoo-files``."""
    parser.add_argument("--out", type=Path, default=ZOO_DIR, metavar="DIR",
                        help="folder of the files (default: baselines/rl/zoo of this checkout)")
    parser.add_argument("--algos", nargs="+", choices=ALGO_NAMES, default=list(ALGO_NAMES),
                        help=f"algorithms (default: all, {' '.join(ALGO_NAMES)})")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 and print the differences if a file is missing or stale")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> int:
    """Write (or check) the files; print one line per file."""
    if args.check:
        stale = stale_zoo_files(args.out, args.algos)
        for diff in stale.values():
            print(diff)
        if stale:
            print(f"{len(stale)} stale file(s): run `shapeservo zoo-files --out {args.out}`")
            return 1
        print(f"{len(args.algos)} zoo file(s) under {args.out} are up to date")
        return 0
    for path in write_zoo_files(args.out, args.algos):
        algo = path.stem
        print(f"{path}  (python -m rl_zoo3.train --algo {ZOO_ALGOS[algo]} --conf-file {path} ...)")
    return 0
