"""The ``shapeservo`` command line (baselines/cli, shapeservo_gym/cli.py) and the packaging promises around it."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

import shapeservo_gym
from baselines.cli import COMMANDS, build_parser, options

REPO = Path(__file__).resolve().parents[1]
NAMES = [c.name for c in COMMANDS]


def cli(*args: str, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shapeservo_gym", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kwargs.pop("cwd", REPO), **kwargs)


def option_strings(name: str) -> list[str]:
    sub = build_parser(only=name)._subparsers._group_actions[0].choices[name]
    return [s for action in sub._actions for s in action.option_strings if s not in ("-h", "--help")]


def test_top_level_help_lists_every_command_and_the_shared_options():
    done = cli("--help")
    assert done.returncode == 0, done.stderr
    for name in NAMES:
        assert f"\n    {name}" in done.stdout, name
    for flag in ("--objects", "--seeds", "--out", "--report", "--workers", "--no-progress"):
        assert flag in done.stdout, flag
    assert cli("--version").stdout.strip() == f"shapeservo {shapeservo_gym.__version__}"


@pytest.mark.parametrize("name", NAMES)
def test_every_command_help_exits_0_and_mentions_its_options(name):
    done = cli(name, "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: shapeservo {name}")
    flags = option_strings(name)
    assert flags or name == "info"
    for flag in flags:
        assert flag in done.stdout, (name, flag)


def test_every_command_has_help_text_on_every_option():
    parser = build_parser()
    for name, sub in parser._subparsers._group_actions[0].choices.items():
        for action in sub._actions:
            assert action.help, (name, action.option_strings)


@pytest.mark.parametrize(
    ("name", "script"), [(c.name, c.script) for c in COMMANDS if c.script and c.name in ("evaluate", "tune")]
)
def test_the_scripts_take_the_same_options(name, script):
    done = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stderr
    for flag in option_strings(name):
        assert flag in done.stdout, (script, flag)
    assert len(Path(REPO, script).read_text().splitlines()) <= 12  # a thin entry point


def test_console_script_is_installed():
    exe = Path(sys.executable).with_name("shapeservo")
    if not exe.exists():
        pytest.fail(f"no console script {exe}: reinstall the project (pip install -e .)")
    done = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "evaluate" in done.stdout, done.stderr
    done = subprocess.run([str(exe), "evaluate", "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "--controllers" in done.stdout, done.stderr


def test_info_prints_every_env_id_and_the_feature_sets():
    done = cli("info")
    assert done.returncode == 0, done.stderr
    for env_id in shapeservo_gym.ENV_IDS:
        assert env_id in done.stdout, env_id
    assert "moments" in done.stdout and "gymnasium" in done.stdout and "FTSMC" in done.stdout
    data = json.loads(cli("info", "--json").stdout)
    assert list(data["envs"]) == list(shapeservo_gym.ENV_IDS)
    assert data["version"] == shapeservo_gym.__version__ and "moments" in data["feature_sets"]
    assert data["envs"][shapeservo_gym.ENV_IDS[0]]["action_space"] == "Box(6,) float32"


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["evaluate", "--objects", "Rope"], ["--objects", "'Rope'", *shapeservo_gym.OBJECT_NAMES]),
        (["evaluate", "--seeds", "-2"], ["--seeds", "-2"]),
        (["tune", "--seeds", "0"], ["--seeds", "0"]),
        (["noise-floor", "--objects", "ElasticCable", "Rope"], ["'Rope'", "RigidBox"]),
        (["evaluate", "--controllers", "PID"], ["--controllers", "'PID'", "FTSMC"]),
        (["evaluate", "--controllers", "--oracles"], ["nothing to run"]),
        (["evaluate", "--workers", "0"], ["--workers", "0"]),
        (["evaluate", "--first-seed", "990", "--seeds", "30"], ["--first-seed 990", "--seeds 30", "1000-1999"]),
        (["evaluate", "--first-seed", "-1"], ["--first-seed", "-1"]),
        (["jacobian", "--duration", "-1"], ["--duration"]),
        (["tune", "--kwargs", "[1]"], ["--kwargs", "JSON object"]),
        (["bench", "--peer", "atari"], ["--peer", "'atari'", "pusht"]),
        (["fly"], ["'fly'", "evaluate"]),
        ([], ["COMMAND"]),
    ],
)
def test_bad_arguments_exit_nonzero_naming_the_argument(args, needles):
    done = cli(*args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    for needle in needles:
        assert needle in done.stderr, (needle, done.stderr)


def test_argument_types():
    assert options.object_name("ShapeServo/RigidBox-v1") == "RigidBox" == options.object_name("RigidBox")
    assert options.positive_int("3") == 3 and options.non_negative_int("0") == 0
    assert options.int_in(1, 10)("10") == 10
    for parse, text in ((options.positive_int, "0"), (options.positive_int, "1.5"), (options.int_in(1, 10), "11"),
                        (options.positive_float, "nan"), (options.positive_float, "0")):
        with pytest.raises(Exception, match="expected"):
            parse(text)


def test_a_tiny_evaluation_through_the_cli_writes_the_outputs_of_the_script(tmp_path):
    args = ["--objects", "RigidBox", "--controllers", "FTSMC", "--oracles", "--seeds", "1", "--max-steps", "12",
            "--difficulties", "default", "--features", "moments", "--workers", "1", "--oracle-every", "0",
            "--no-progress", "--first-seed", "1"]
    done = cli("evaluate", *args, "--out", str(tmp_path / "cli"), "--report", str(tmp_path / "cli.md"), timeout=300)
    assert done.returncode == 0, done.stderr
    assert "1 episodes in" in done.stdout and f"wrote {tmp_path / 'cli.md'}" in done.stdout
    for name in ("metrics.csv", "table_RigidBox.md", "run.json", "errors_RigidBox.png"):
        assert (tmp_path / "cli" / name).stat().st_size > 0, name
    run = json.loads((tmp_path / "cli" / "run.json").read_text())
    assert run["command"].startswith("shapeservo evaluate --objects RigidBox")
    assert "Generated by `shapeservo evaluate --objects RigidBox" in (tmp_path / "cli.md").read_text()
    assert "reporting seeds 1001 (1 task" in (tmp_path / "cli.md").read_text() and run["first_seed"] == 1

    with open(tmp_path / "cli" / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["object"], r["policy"], r["seed"], r["steps"]) for r in rows] == [("RigidBox", "FTSMC", "1001", "12")]


def test_the_script_and_the_cli_parse_the_same_arguments_alike(monkeypatch):
    import baselines.cli as cli_module

    argv = ["--objects", "ShapeServo/RigidBox-v1", "ElasticCable", "--controllers", "FTSMC", "--seeds", "2"]
    seen = {}

    def fake_run(args, invocation, parser):
        seen[invocation.prefix] = (vars(args), invocation.argv)

    module = cli_module.load(next(c for c in COMMANDS if c.name == "evaluate"))
    monkeypatch.setattr(module, "run", fake_run)
    assert cli_module.main(["evaluate", *argv]) == 0
    assert cli_module.script_main("evaluate", argv) == 0
    cli_args, cli_argv = seen[("shapeservo", "evaluate")]
    script_args, script_argv = seen[("python", "scripts/evaluate.py")]
    assert cli_args == script_args and cli_argv == script_argv == tuple(argv)
    assert cli_args["objects"] == ["RigidBox", "ElasticCable"] and cli_args["out"] == Path("results")


def test_bench_renders_a_saved_run_naming_the_cli(tmp_path):
    from tests.test_benchmarking import fake_results

    saved, page = tmp_path / "run.json", tmp_path / "page.md"
    saved.write_text(json.dumps(fake_results()))
    done = cli("bench", "--from-json", str(saved), "--docs", str(page))
    assert done.returncode == 0, done.stderr
    assert page.read_text().startswith("# Benchmarks\n\nGenerated by `shapeservo bench --docs docs/benchmarks.md")


def test_import_shapeservo_gym_imports_no_optional_dependency_nor_baselines():
    code = (
        "import sys, shapeservo_gym, shapeservo_gym.cli, gymnasium as gym\n"
        "gym.make(shapeservo_gym.ENV_IDS[0]).reset(seed=0)\n"
        "bad = [m for m in ('matplotlib', 'tqdm', 'sklearn', 'baselines', 'torch', 'stable_baselines3') "
        "if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_importing_the_reporting_modules_leaves_the_matplotlib_backend_alone():
    code = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "import baselines.reporting, baselines.suite, baselines.jacobian_study, baselines.rl.report, baselines.cli\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_a_missing_extra_is_named_and_the_light_commands_still_run():
    # matplotlib, tqdm and scikit-learn blocked, as after a plain `pip install -e .` (no `eval` extra)
    code = (
        "import sys\n"
        "for m in ('matplotlib', 'tqdm', 'sklearn'):\n"
        "    sys.modules[m] = None\n"
        "from shapeservo_gym.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)

    assert run("--help").returncode == 0
    info = run("info")
    assert info.returncode == 0 and shapeservo_gym.ENV_IDS[0] in info.stdout, info.stderr
    assert "matplotlib" in info.stdout
    done = run("evaluate", "--help")
    assert done.returncode != 0 and "'eval' extra" in done.stderr and 'pip install -e ".[eval]"' in done.stderr
