"""The ``shapeservo`` command line: one subcommand per job of the project.

``shapeservo COMMAND [options]`` (installed by ``pip install -e .``; also ``python -m shapeservo_gym``). Each job
lives in a module of this package with two functions, ``add_arguments(parser)`` and
``run(args, invocation, parser)``; the CLI and the thin entry points in ``scripts/`` (``python scripts/evaluate.py``
and the others, kept for the commands in the docs) build the same parser and call the same ``run``, so they take the
same options and write the same outputs. A job's module is imported only when that job is called, so
``shapeservo --help`` and the light jobs need none of the optional dependencies; a job whose extra is not installed
says which one to install.

Options shared by several jobs are defined once, in :mod:`baselines.cli.options`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from baselines.cli.options import Invocation

PROG = "shapeservo"


@dataclass(frozen=True)
class Command:
    """One subcommand: its name, the module that implements it, a one-line help, the script that also runs it
    and the pip extra it needs (``""``: none beyond the core dependencies).
    """

    name: str
    module: str
    help: str
    script: str | None
    extra: str


COMMANDS: tuple[Command, ...] = (
    Command("evaluate", "baselines.cli.evaluate",
            "score the reference controllers and the oracles and write the tables and figures (the main job)",
            "scripts/evaluate.py", "eval"),
    Command("train", "baselines.cli.train", "train an RL baseline (PPO, SAC, TD3, SAC+HER, TQC+HER) on one object",
            "scripts/train.py", "rl"),
    Command("study", "baselines.cli.study", "run the RL study of docs/rl.md: every (algorithm, object, seed) run",
            "scripts/rl_study.py", "rl"),
    Command("report", "baselines.cli.report",
            "score trained RL agents beside the controllers and write docs/rl.md", "scripts/rl_report.py", "rl"),
    Command("zoo-files", "baselines.cli.zoo_files",
            "write the rl-baselines3-zoo hyperparameter files (baselines/rl/zoo/) from baselines/rl/hyperparams.py",
            None, "rl"),
    Command("bc", "baselines.cli.bc",
            "train and score behaviour cloning on the controllers' Minari datasets (and demo-seeded SAC+HER)",
            "scripts/bc.py", "rl"),
    Command("datasets", "baselines.cli.datasets",
            "record the reference controllers' episodes as Minari datasets (shapeservo/<object>/<controller>-v0)",
            "scripts/make_datasets.py", "data"),
    Command("bench", "baselines.cli.bench", "benchmark the suite's speed (optionally against a peer env)",
            "scripts/benchmark.py", "eval"),
    Command("jacobian", "baselines.cli.jacobian", "the Jacobian estimation study (paper Sect. VI-B, Fig. 3/9)",
            "scripts/jacobian_study.py", "eval"),
    Command("descent", "baselines.cli.descent",
            "the descent study: does a Jacobian estimate point the law toward the goal? (issue #11)",
            "scripts/descent_study.py", "eval"),
    Command("render", "baselines.cli.render", "render each object at its start and at its goal (README gallery)",
            "scripts/render_objects.py", ""),
    Command("representations", "baselines.cli.representations",
            "the representation study: the controllers with each feature set on the same tasks",
            "scripts/representation_study.py", "eval"),
    Command("noise-floor", "baselines.cli.noise_floor", "measure the feature noise floor at rest per object",
            "scripts/noise_floor.py", ""),
    Command("robustness", "baselines.cli.robustness",
            "the robustness study: the controllers under each perturbation family and level (docs/robustness.md)",
            "scripts/robustness.py", "eval"),
    Command("soak", "baselines.cli.soak",
            "the soak and fault run: long random and saturated rollouts under every perturbation family",
            "scripts/soak.py", ""),
    Command("tune", "baselines.cli.tune", "score controller settings on the tuning tasks (seeds 2000+)",
            "scripts/tune_controllers.py", ""),
    Command("info", "baselines.cli.info", "print the env ids, their spaces, the feature sets and package versions",
            None, ""),
)

#: Optional dependencies a job may miss, by top-level module -> the extra that installs it.
_EXTRA_OF_MODULE = {
    "matplotlib": "eval", "tqdm": "eval", "sklearn": "eval",
    "stable_baselines3": "rl", "torch": "rl", "tensorboard": "rl", "pygame": "render", "moviepy": "video",
    "sb3_contrib": "rl", "yaml": "rl", "rl_zoo3": "zoo", "minari": "data", "h5py": "data",
}

_EPILOG = """\
options shared by several commands (same meaning everywhere; defaults per command):
  --objects OBJECT [OBJECT ...]  object names or env ids (ElasticCable or ShapeServo/ElasticCable-v1);
                                 an unknown one is an error that lists the known ones
  --seeds N                      number of task (or training) seeds, N >= 1
  --out DIR                      output folder
  --report FILE                  also write a Markdown report
  --workers N                    processes, N >= 1
  --no-progress                  no progress bar
  --backend {local,ray}          where the jobs run: a local process pool, or Ray (evaluate, study)
  --address ADDR                 with --backend ray: the Ray cluster to join (default: start a local one)

examples:
  shapeservo info
  shapeservo evaluate                                   # the main job -> results/
  shapeservo evaluate --objects RigidBox --controllers FTSMC --oracles --seeds 2 --max-steps 60 --out /tmp/r
  shapeservo train --algo sac_her --env ElasticCable --steps 200000 --seed 0
  shapeservo bench --quick --objects ElasticCable --peer pusht

Run 'shapeservo COMMAND --help' for the options of a command. Each command also runs as its script in
scripts/ (python scripts/evaluate.py, ...) with the same options.
"""


def _command(name: str) -> Command:
    return next(c for c in COMMANDS if c.name == name)


def load(command: Command) -> ModuleType:
    """Import the module of ``command``.

    Raises:
        SystemExit: an optional dependency of the job is missing (the message names the extra to install).
    """
    try:
        return importlib.import_module(command.module)
    except ModuleNotFoundError as exc:
        top = (exc.name or "").partition(".")[0]
        if top not in _EXTRA_OF_MODULE:
            raise
        extra = command.extra or _EXTRA_OF_MODULE[top]
        raise SystemExit(
            f"{PROG} {command.name}: the optional dependency {top!r} is missing; install the {extra!r} extra: "
            f"pip install -e \".[{extra}]\" (from a checkout) or pip install \"shapeservo-gym[{extra}]\""
        ) from None


def _describe(module: ModuleType) -> str:
    return (module.__doc__ or "").strip()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``shapeservo`` parser; ``only``: populate that subcommand only (the others are listed, not imported).

    ``only=None`` builds every subcommand, importing every job module (and so every optional dependency).
    """
    import shapeservo_gym

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="shapeservo-gym: Gymnasium environments, reference controllers, RL baselines and the "
        "scripts that regenerate the project's tables and figures.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {shapeservo_gym.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    sub.required = True
    for command in COMMANDS:
        if only is not None and command.name != only:
            sub.add_parser(command.name, help=command.help, add_help=False)
            continue
        module = load(command)
        p = sub.add_parser(
            command.name, help=command.help, description=_describe(module),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_command=command, _parser=p)
    return parser


def _requested(argv: Sequence[str]) -> str | None:
    names = {c.name for c in COMMANDS}
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in names else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``shapeservo`` and ``python -m shapeservo_gym``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = _requested(argv)
    parser = build_parser(only=name or "")
    args = parser.parse_args(argv)
    command: Command = vars(args).pop("_command")  # set by build_parser, not options of the job
    sub: argparse.ArgumentParser = vars(args).pop("_parser")
    del args.command  # the subparsers' dest: the job's namespace is the one its script would parse
    rest = argv[argv.index(command.name) + 1:]
    code = load(command).run(args, Invocation((PROG, command.name), tuple(rest)), sub)
    return int(code or 0)


def script_main(name: str, argv: Sequence[str] | None = None) -> int:
    """Entry point of the script of the subcommand ``name`` (``scripts/<script>.py``): same options, same run."""
    command = _command(name)
    module = load(command)
    parser = argparse.ArgumentParser(
        prog=Path(command.script or sys.argv[0]).name,
        description=_describe(module),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    module.add_arguments(parser)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    code = module.run(args, Invocation(("python", command.script or ""), tuple(argv)), parser)
    return int(code or 0)


__all__ = ["COMMANDS", "PROG", "Command", "build_parser", "load", "main", "script_main"]
