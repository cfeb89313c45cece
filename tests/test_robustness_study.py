"""The robustness study (baselines/robustness_study.py, ``shapeservo robustness``): grid, tables, verdict rules, CLI."""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from baselines import robustness_study as rs
from baselines.cli import main, script_main
from baselines.cli import robustness as cli
from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode
from baselines.statistics import PairedDifference
from shapeservo_gym.perturbations import PerturbationConfig

REPO = Path(__file__).resolve().parents[1]
BOX = "ShapeServo/RigidBox-v1"
STEPS = 60


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """RigidBox, FTSMC, two families at levels 0 and 2, two seeds, 60 steps: 6 episodes."""
    out = tmp_path_factory.mktemp("robustness")
    result = rs.run_study(
        out / "out", objects=["RigidBox"], controllers=["FTSMC"], families=["actuation", "time_varying"],
        levels=[2, 0], n_seeds=2, workers=1, max_steps=STEPS, report=out / "robustness.md", progress=False,
        command="TEST-COMMAND",
    )  # fmt: skip
    return out, result


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_the_grid_is_what_was_asked(study):
    out, result = study
    got = sorted((r["object"], r["policy"], r["family"], r["level"], r["seed"], r["steps"]) for r in result["rows"])
    want = sorted(
        [("RigidBox", "FTSMC", "nominal", 0, s, STEPS) for s in (1000, 1001)]
        + [("RigidBox", "FTSMC", f, 2, s, STEPS) for f in ("actuation", "time_varying") for s in (1000, 1001)]
    )
    assert got == want
    csv_rows = _read_csv(out / "out" / "metrics.csv")
    assert len(csv_rows) == 6
    assert {(r["family"], r["level"], r["seed"]) for r in csv_rows} == {
        (f, lev, s) for f, lev in (("nominal", "0"), ("actuation", "2"), ("time_varying", "2"))
        for s in ("1000", "1001")
    }  # fmt: skip
    cells = _read_csv(out / "out" / "cells.csv")
    assert sorted((c["object"], c["controller"], c["family"], c["level"]) for c in cells) == sorted(
        (o, "FTSMC", f, lev) for o in ("RigidBox", "all") for f in ("actuation", "time_varying") for lev in ("0", "2")
    )
    meta = json.loads((out / "out" / "run.json").read_text())
    assert meta["levels"] == [0, 2] and meta["seeds"] == [1000, 1001] and meta["episodes"] == 6
    for name in ("held_vs_level.png", "distance_vs_level.png", "held_by_object.png"):
        data = (out / "out" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_the_table_equals_the_numbers_recomputed_from_the_episode_rows(study):
    out, _ = study
    rows = _read_csv(out / "out" / "metrics.csv")
    cells = _read_csv(out / "out" / "cells.csv")
    for c in cells:
        fam = "nominal" if c["level"] == "0" else c["family"]
        g = [r for r in rows if r["family"] == fam and r["level"] == c["level"] and r["policy"] == c["controller"]
             and c["object"] in ("all", r["object"])]  # fmt: skip
        assert int(c["n"]) == len(g) == 2
        held = [r["held"] == "True" for r in g]
        assert float(c["held"]) == pytest.approx(np.mean(held))
        assert int(c["held_count"]) == sum(held)
        dist = np.array([float(r["final_contour_distance"]) for r in g])
        assert float(c["distance_median"]) == pytest.approx(np.median(dist))
        assert float(c["distance_p90"]) == pytest.approx(np.percentile(dist, 90))
        assert float(c["IAE_median"]) == pytest.approx(np.median([float(r["IAE"]) for r in g]))
        assert int(c["failures"]) == sum(r["failure"] != "" for r in g)


def test_the_nominal_level_is_the_unperturbed_run_bit_for_bit(study):
    _, result = study
    env = gym.make(BOX, **EVAL_ENV_KWARGS)
    try:
        for seed in (1000, 1001):
            ref = run_episode(env, CONTROLLERS["FTSMC"].from_env(env), seed, policy_name="FTSMC", max_steps=STEPS)
            ref_row = ref.summary()
            (row,) = [r for r in result["rows"] if r["family"] == "nominal" and r["seed"] == seed]
            for key in ("IAE", "final_error", "min_error", "initial_error", "final_contour_distance", "held"):
                assert row[key] == ref_row[key], key
    finally:
        env.close()
    assert rs.perturbation_config("actuation", 0) is None
    assert rs.perturbation_config("nominal", 0) is None
    assert rs.perturbation_config("camera", 3) == PerturbationConfig.level("camera", 3)


def test_the_perturbed_levels_run_the_perturbation(study):
    out, result = study
    by = {(r["family"], r["seed"]): r for r in result["rows"]}
    for seed in (1000, 1001):
        act, nom = by[("actuation", seed)], by[("nominal", seed)]
        assert act["p_actuation_delay"] == 2.0  # drawn and reported by the env at level 2
        assert 0.0 < act["p_actuation_gain"] <= 1.1 + 1e-12
        assert act["IAE"] != nom["IAE"]
        # the actuation family draws after the goal: the same start and goal as nominal
        assert act["initial_error"] == nom["initial_error"]
        assert (act["goal_u"], act["goal_v"]) == (nom["goal_u"], nom["goal_v"])
        assert "p_time_varying_sign" in by[("time_varying", seed)]
    check = rs.same_task_check(result["rows"])
    assert check["actuation"]["start_px"] == 0.0 and check["actuation"]["identical"] == 0
    assert check["time_varying"]["identical"] == 2  # the RigidBox has no springs to drift
    assert "nominal" not in {r["family"] for r in result["rows"] if "p_actuation_delay" in r}


def test_the_report_states_command_machine_date_seeds_and_numbers(study):
    out, result = study
    text = (out / "robustness.md").read_text()
    meta = result["meta"]
    assert "`TEST-COMMAND`" in text and meta["machine"] in text and meta["date_utc"] in text
    assert "seeds 1000-1001" in text and "wall time" in text and "Episodes cut at 60 steps" in text
    assert "Every number on this page is a rate, a median or a p90 over those tasks" in text
    assert "held_vs_level.png" in text and "distance_vs_level.png" in text
    nominal = np.mean([r["held"] for r in result["rows"] if r["family"] == "nominal"])
    assert f"Nominal held rate (all objects pooled): FTSMC {nominal:.0%}." in text
    (v,) = [v for v in result["verdicts"] if v.claim == "model-free"]
    assert f"| model-free | FTSMC | **{v.verdict}** |" in text
    assert not [v for v in result["verdicts"] if v.claim == "SMC robust"]  # needs all four controllers


# ---------------------------------------------------------------------- verdict rules on synthetic data
def _rows(controller: str, family: str, nominal: list[bool], perturbed: list[bool], env_id: str = BOX) -> list[dict]:
    out = []
    for i, (h0, h2) in enumerate(zip(nominal, perturbed)):
        seed = 1000 + i
        out.append({"env_id": env_id, "object": "RigidBox", "policy": controller, "seed": seed,
                    "family": "nominal", "level": 0, "held": h0})
        out.append({"env_id": env_id, "object": "RigidBox", "policy": controller, "seed": seed,
                    "family": family, "level": 2, "held": h2})  # fmt: skip
    return out


def _dedup_nominal(rows: list[dict]) -> list[dict]:
    seen, out = set(), []
    for r in rows:
        key = (r["env_id"], r["policy"], r["seed"], r["family"], r["level"])
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


N = 40


@pytest.mark.parametrize(
    ("perturbed_held", "word"),
    [
        (N, "supported"),  # no drop: CI [0, 0] above -10 points
        (0, "refuted"),  # drop of 100 points
        (N - 4, "cannot separate"),  # mean drop 10 points: the CI straddles -10 points
        (N - 1, "supported"),  # mean drop 2.5 points, CI about [-7.5, 0]
    ],
)
def test_model_free_rule_on_synthetic_data(perturbed_held, word):
    rows = _rows("RLS", "unknown_object", [True] * N, [i < perturbed_held for i in range(N)])
    rows += _rows("RLS", "time_varying", [True] * N, [True] * N)
    (v,) = rs.claim_verdicts(_dedup_nominal(rows), ["RLS"])
    assert v.claim == "model-free" and v.scope == "RLS"
    d = v.evidence["unknown_object: held(L2) - held(L0)"]
    assert d.mean == pytest.approx(perturbed_held / N - 1.0) and d.n == N
    assert rs.model_free_word(d) == word
    assert v.verdict == word  # time_varying is supported: the worse word is unknown_object's


def test_model_free_words_from_intervals():
    def pd(low, high, n=10):
        return PairedDifference((low + high) / 2, low, high, n, n)

    assert rs.model_free_word(pd(-0.09, 0.0)) == "supported"
    assert rs.model_free_word(pd(-0.30, -0.11)) == "refuted"
    assert rs.model_free_word(pd(-0.12, -0.05)) == "cannot separate"
    assert rs.model_free_word(pd(-0.5, 0.2)) == "cannot separate"
    assert rs.model_free_word(PairedDifference(math.nan, math.nan, math.nan, 0, 5)) == "cannot separate"
    assert rs.model_free_word(pd(-0.09, 0.0), margin=0.05) == "cannot separate"


def _smc_rows(drops: dict[str, int], family: str) -> list[dict]:
    """Every controller holds all N nominal tasks; at level 2 it loses the first ``drops[c]`` of them."""
    rows = []
    for c, k in drops.items():
        rows += _rows(c, family, [True] * N, [i >= k for i in range(N)])
    return rows


@pytest.mark.parametrize(
    ("drops", "word"),
    [
        ({"LSMC": 0, "FTSMC": 0, "RLS": 20, "LKF": 30}, "supported"),
        ({"LSMC": 25, "FTSMC": 30, "RLS": 0, "LKF": 2}, "refuted"),
        ({"LSMC": 5, "FTSMC": 5, "RLS": 5, "LKF": 5}, "cannot separate"),
    ],
)
def test_smc_rule_on_synthetic_data(drops, word):
    rows = _smc_rows(drops, "actuation")
    verdicts = rs.claim_verdicts(rows, list(drops))
    smc = {v.scope: v for v in verdicts if v.claim == "SMC robust"}
    assert set(smc) == {"actuation", "all"}
    d = smc["actuation"].evidence["actuation: SMC drop - RLS/LKF drop"]
    want = -(drops["LSMC"] + drops["FTSMC"]) / (2 * N) + (drops["RLS"] + drops["LKF"]) / (2 * N)
    assert d.mean == pytest.approx(want) and d.n == N
    assert smc["actuation"].verdict == word and smc["all"].verdict == word
    pair = smc["actuation"].evidence["actuation: FTSMC drop - RLS drop"]
    assert pair.mean == pytest.approx((drops["RLS"] - drops["FTSMC"]) / N)


def test_smc_claim_takes_the_worse_family():
    rows = _smc_rows({"LSMC": 0, "FTSMC": 0, "RLS": 20, "LKF": 20}, "unknown_object")
    rows += _smc_rows({"LSMC": 20, "FTSMC": 20, "RLS": 0, "LKF": 0}, "time_varying")
    verdicts = rs.claim_verdicts(_dedup_nominal(rows), ["RLS", "LKF", "LSMC", "FTSMC"])
    smc = {v.scope: v.verdict for v in verdicts if v.claim == "SMC robust"}
    assert smc == {"unknown_object": "supported", "time_varying": "refuted", "all": "refuted"}
    mf = {v.scope: v.verdict for v in verdicts if v.claim == "model-free"}
    assert mf == {"RLS": "refuted", "LKF": "refuted", "LSMC": "refuted", "FTSMC": "refuted"}


# ---------------------------------------------------------------------- arguments
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robustness")
    cli.add_arguments(p)
    return p


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--families", "wind"], "--families"),
        (["--levels", "4"], "--levels"),
        (["--levels", "x"], "--levels"),
        (["--controllers", "PID"], "--controllers"),
        (["--max-steps", "0"], "--max-steps"),
        (["--seeds", "0"], "--seeds"),
        (["--objects", "Jelly"], "--objects"),
        (["--workers", "-1"], "--workers"),
    ],
)
def test_bad_arguments_exit_naming_the_argument(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(argv)
    assert exc.value.code == 2
    assert flag in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "flag", "words"),
    [
        (["--levels", "1", "2"], "--levels", "include 0"),
        (["--families", "camera", "camera"], "--families", "twice"),
        (["--levels", "0", "2", "2"], "--levels", "twice"),
        (["--controllers", "RLS", "RLS"], "--controllers", "twice"),
    ],
)
def test_bad_combinations_exit_before_running(argv, flag, words, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        script_main("robustness", [*argv, "--out", str(tmp_path / "o"), "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert flag in err and words in err
    assert not (tmp_path / "o").exists()


def test_defaults():
    args = _parser().parse_args([])
    assert args.levels == [0, 1, 2, 3] and args.families == ["unknown_object", "time_varying", "camera", "actuation"]
    assert args.controllers == list(CONTROLLERS) and args.seeds == rs.DEFAULT_N_SEEDS
    assert args.out == Path("results/robustness") and args.report is None and args.max_steps is None


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"levels": [1, 2]}, "levels"),
        ({"levels": [0, 5]}, "levels"),
        ({"families": ["wind"]}, "families"),
        ({"families": []}, "families"),
        ({"controllers": ["PID"]}, "controllers"),
        ({"objects": ["Jelly"]}, "objects"),
        ({"n_seeds": 0}, "n_seeds"),
        ({"max_steps": 0}, "max_steps"),
    ],
)
def test_run_study_rejects_bad_arguments(kwargs, name, tmp_path):
    with pytest.raises((TypeError, ValueError), match=name):
        rs.run_study(tmp_path / "o", **{"objects": ["RigidBox"], **kwargs})
    assert not (tmp_path / "o").exists()


def test_the_cli_and_the_script_run_the_same_job(tmp_path, capsys):
    argv = ["--objects", "RigidBox", "--controllers", "LKF", "--families", "camera", "--levels", "0", "1",
            "--seeds", "1", "--max-steps", "10", "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(["robustness", *argv, "--out", str(tmp_path / "a"), "--report", str(tmp_path / "a.md")]) == 0
    assert "2 episodes" in capsys.readouterr().out
    rows = _read_csv(tmp_path / "a" / "metrics.csv")
    assert [(r["family"], r["level"]) for r in rows] == [("nominal", "0"), ("camera", "1")]
    assert "`shapeservo robustness --objects RigidBox" in (tmp_path / "a.md").read_text()
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "robustness.py"), "--help"],
                          capture_output=True, text=True, cwd=REPO, check=True)  # fmt: skip
    assert "--families" in proc.stdout and "--levels" in proc.stdout and "--max-steps" in proc.stdout


def test_a_process_pool_gives_the_same_rows_as_one_process(study, tmp_path):
    _, result = study
    pooled = rs.run_study(
        tmp_path / "o", objects=["RigidBox"], controllers=["FTSMC"], families=["actuation"], levels=[0, 2],
        n_seeds=1, workers=2, max_steps=STEPS, progress=False,
    )  # fmt: skip
    one = {(r["family"], r["seed"]): r for r in result["rows"]}
    assert [(r["family"], r["seed"]) for r in pooled["rows"]] == [("nominal", 1000), ("actuation", 1000)]
    for r in pooled["rows"]:
        for key in ("IAE", "final_error", "final_contour_distance", "held"):
            assert r[key] == one[(r["family"], r["seed"])][key], key
