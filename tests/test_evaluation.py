"""The evaluation harness and the main job's output folder."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES
from baselines.evaluation import (
    EVAL_ENV_KWARGS,
    REPORTING_SEED_BASE,
    TUNING_SEED_BASE,
    EpisodeRecord,
    evaluate,
    is_oracle,
    run_episode,
    task_seeds,
    tuning_seeds,
)
from baselines.suite import CONDITIONS, make_policy, run_evaluation, select_conditions
from shapeservo_gym import metrics


class ZeroPolicy:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(6, dtype=np.float32), state


def test_task_seeds_are_fixed():
    assert task_seeds(3) == [1000, 1001, 1002]
    with pytest.raises(ValueError):
        task_seeds(0)


def test_reporting_and_tuning_seeds_never_overlap():
    assert REPORTING_SEED_BASE == 1000 and TUNING_SEED_BASE == 2000
    assert tuning_seeds(2) == [2000, 2001]
    assert not set(task_seeds(1000)) & set(tuning_seeds(1000))
    with pytest.raises(ValueError):
        task_seeds(1001)  # would run into the tuning seeds


def test_tuning_seeds_from_a_later_first_seed_stay_tuning_seeds():
    assert tuning_seeds(3, first=96) == [2096, 2097, 2098]
    assert tuning_seeds(2, 998) == [2998, 2999]
    with pytest.raises(ValueError, match="^n "):
        tuning_seeds(3, first=998)
    with pytest.raises(ValueError, match="^first "):
        tuning_seeds(1, first=1000)
    with pytest.raises(TypeError, match="^first "):
        tuning_seeds(1, first=1.0)


def test_task_seeds_from_a_later_first_seed_stay_reporting_seeds():
    assert task_seeds(3, first=30) == [1030, 1031, 1032]
    assert task_seeds(2, 998) == [1998, 1999]
    with pytest.raises(ValueError, match="^n "):
        task_seeds(3, first=998)  # 2000 is a tuning seed
    with pytest.raises(ValueError, match="^first "):
        task_seeds(1, first=-1)
    with pytest.raises(TypeError, match="^first "):
        task_seeds(1, first=1.0)


def test_run_episode_records_everything():
    env = gym.make("ShapeServo/ElasticCable-v1", **EVAL_ENV_KWARGS)
    rec = run_episode(env, ZeroPolicy(), seed=1000, max_steps=12, contour_every=5)
    assert rec.steps == 12
    assert rec.errors.shape == (13,) and rec.features.shape == (13, 10) and rec.velocities.shape == (12, 6)
    assert len(rec.contours) == 4  # k = 0, 5, 10 and the last
    np.testing.assert_allclose(rec.velocities, 0.0)
    assert not rec.success and rec.jacobians is None and not rec.oracle
    row = rec.summary()
    for key in (
        "held",
        "reached",
        "last_entry_time",
        "saturation_share",
        "final_contour_distance",
        "mirror_distance",
        "mirror_end",
        "T_max",
        "t_d",
        "t_s",
        "IAE",
        "success",
        "steps",
        "seed",
        "policy",
        "oracle",
        "failure",
        "jacobian_error",
    ):
        assert key in row, key
    assert row["T_max"] == 13  # never converged: the episode length
    assert row["steps"] == rec.steps == 12  # control steps, not overwritten with another meaning
    assert row["success"] is row["reached"] is False and row["held"] is False
    assert row["last_entry_time"] is None and row["saturation_share"] is None
    assert row["IAE"] == pytest.approx(rec.errors.sum() * rec.dt)
    assert row["final_contour_distance"] == pytest.approx(rec.final_contour_distance)
    assert rec.final_contour_distance == pytest.approx(env.unwrapped.contour_distance())  # the env's, on demand
    env.close()


def test_held_and_reached_agree_with_the_errors():
    env = gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS)
    rec = run_episode(env, ORACLES["Oracle-pose"].from_env(env), seed=1000, max_steps=150)
    row = rec.summary()
    inside = rec.errors <= rec.tolerance
    assert row["reached"] is rec.reached is bool(inside.any())
    m = round(metrics.HOLD_WINDOW_S / rec.dt)
    assert row["held"] is rec.held is bool(inside[-1] and inside[-m:].sum() >= 0.9 * m)
    assert row["held"], "the goal's gripper poses reproduce the goal: the episode must hold it"
    entries = np.flatnonzero(inside & np.r_[True, ~inside[:-1]])
    assert row["last_entry_time"] == pytest.approx(entries[-1] * rec.dt)
    assert row["mirror_end"] is False and row["final_contour_distance"] < 3.0
    # the env's own flag is the same predicate
    obs, info = env.reset(seed=1000)
    assert info["is_success"] is metrics.within_tolerance(info["shape_error"], rec.tolerance)
    env.close()


def _record(errors, failure=None):
    """An EpisodeRecord with the given ``||e1||`` per step (30 Hz, tolerance 0.03) and a fixed contour."""
    from shapeservo_gym.features import resample_contour

    errors = np.asarray(errors, dtype=float)
    steps = errors.size - 1
    outline = np.array([[0, 0], [120, 0], [120, 30], [30, 30], [30, 80], [0, 80]], dtype=float) + 260.0
    contour = resample_contour(outline, 300)
    return EpisodeRecord(
        env_id="ShapeServo/RigidBox-v1",
        policy="synthetic",
        seed=2000,
        dt=1 / 30,
        tolerance=0.03,
        errors=errors,
        features=np.zeros((steps + 1, 10)),
        goal_features=np.zeros(10),
        velocities=np.zeros((steps, 6)),
        contours=[contour, contour],
        goal_contour=contour,
        failure=failure,
        steps=steps,
        velocity_limits=np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2]),
    )


def test_record_held_is_not_judged_on_the_last_step():
    # Inside at the last step AND on >= 90 % of the last 2 s (54 of the last 60 samples), no failure.
    inside, outside = 0.01, 0.1
    last_only = np.full(200, outside)
    last_only[-1] = inside
    misses = np.full(200, inside)
    misses[[-2, -10, -20, -30, -40, -50, -60]] = outside  # 53 / 60 inside, inside at the end
    enough = misses.copy()
    enough[-50] = inside  # 54 / 60
    for errors, expected in ((last_only, False), (misses, False), (enough, True)):
        rec = _record(errors)
        assert rec.reached is True
        assert rec.held is expected is metrics.held(errors, 0.03, 1 / 30)
        assert rec.summary()["held"] is expected and rec.curves()["held"] is expected
    failed = _record(enough, failure="out_of_view")
    assert failed.held is False and failed.summary()["held"] is False and failed.reached is True


@pytest.mark.parametrize("name", sorted(ORACLES))
def test_oracles_are_marked(name):
    env = gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS)
    policy = ORACLES[name].from_env(env)
    rec = run_episode(env, policy, seed=1000, policy_name=name, max_steps=3)
    assert rec.oracle and rec.summary()["oracle"] is True and rec.curves()["oracle"] is True
    assert is_oracle(name=name) and not is_oracle(CONTROLLERS["FTSMC"].from_env(env), "FTSMC")
    env.close()


def test_controller_records_jacobian_and_oracle_error():
    env = gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS)
    policy = CONTROLLERS["FTSMC"].from_env(env)
    rec = run_episode(env, policy, seed=1000, max_steps=60, oracle_every=30)
    assert rec.jacobians.shape == (60, 10, 6)
    assert set(rec.jacobian_error) == {30, 60}
    assert all(np.isfinite(v) for v in rec.jacobian_error.values())
    env.close()


def test_evaluate_same_tasks_for_every_policy():
    a = evaluate("ShapeServo/PlasticFolder-v1", ZeroPolicy(), seeds=[1000, 1001], max_steps=3)
    b = evaluate("ShapeServo/PlasticFolder-v1", ZeroPolicy(), seeds=[1000, 1001], max_steps=3)
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.goal_features, rb.goal_features)
        np.testing.assert_array_equal(ra.errors, rb.errors)


def test_conditions_are_selected_by_difficulty_and_features():
    assert [c.name for c in CONDITIONS] == ["default", "hard", "reflection"]
    assert [c.name for c in select_conditions(["default"], None)] == ["default", "reflection"]
    assert [c.name for c in select_conditions(None, ["moments"])] == ["default", "hard"]
    with pytest.raises(ValueError, match="^difficulties must be one of"):
        select_conditions(["easy"], None)
    with pytest.raises(ValueError, match=r"^features must be one of .*did you mean 'moments'\?"):
        select_conditions(None, ["moment"])
    with pytest.raises(TypeError, match="^difficulties must be a str"):
        select_conditions([None], None)
    with pytest.raises(ValueError, match="no condition"):
        select_conditions(["hard"], ["moments_reflection"])


def test_run_evaluation_writes_the_folder(tmp_path):
    out = tmp_path / "results"
    report = tmp_path / "results.md"
    result = run_evaluation(
        out,
        objects=["ShapeServo/RigidBox-v1"],
        controllers=["FTSMC", "RLS"],
        n_seeds=1,
        workers=1,
        oracle_every=0,
        report=report,
        progress=False,
        oracles=["Oracle-pose"],
        difficulties=["default"],
        features=["moments"],
        max_steps=20,
    )
    assert len(result["rows"]) == 3 and result["conditions"] == ["default"]
    for name in (
        "metrics.csv",
        "table_RigidBox.md",
        "errors_RigidBox.png",
        "contours_RigidBox.png",
        "held_default.png",
        "final_contours_default.png",
        "feature_profiles.png",
        "run.json",
    ):
        assert (out / name).stat().st_size > 0, name
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["policy"] for r in rows} == {"FTSMC", "RLS", "Oracle-pose"}
    assert {(r["policy"], r["oracle"]) for r in rows} == {("FTSMC", "False"), ("RLS", "False"), ("Oracle-pose", "True")}
    assert {(r["difficulty"], r["features"], r["condition"]) for r in rows} == {("default", "moments", "default")}
    table = (out / "table_RigidBox.md").read_text()
    lines = [line for line in table.splitlines() if line.startswith("| ")]
    assert lines[0].startswith("| policy | held | reached |")
    assert lines[-1].startswith("| Oracle-pose† |")  # oracles last, marked
    text = report.read_text()
    for part in (
        "## Held rate",
        "## The paper's claims",
        "## Oracles",
        "## Per object",
        "| FTSMC |",
        "reporting seeds 1000 (1 task",
        "tuning seeds 2000",
        "per object, the exploration options of `baselines.controllers.object_defaults` (RigidBox: "
        "`exploration_steps=2`)",  # the box's entry, the one object of this run
    ):
        assert part in text, part
    assert json.loads((out / "run.json").read_text())["object_defaults"] == {"RigidBox": {"exploration_steps": 2}}
    with pytest.raises(ValueError, match="^controllers must be one of"):
        run_evaluation(out, controllers=["PID"], progress=False)
    with pytest.raises(ValueError, match="^oracles must be one of"):
        run_evaluation(out, oracles=["Oracle-X"], progress=False)


def test_each_condition_runs_its_own_oracles_and_the_jacobian_error_on_its_seeds(tmp_path):
    """Each oracle runs where it bounds a target: Oracle-FTSMC on the default and hard goals, not the reflection's."""
    from baselines.suite import CONDITIONS

    assert {c.name: set(c.oracles) for c in CONDITIONS} == {
        "default": {"Oracle-J", "Oracle-pose", "Oracle-FTSMC"},  # every target of the default goals
        "hard": {"Oracle-pose", "Oracle-FTSMC"},  # FTSMC's hard-goal target
        "reflection": {"Oracle-J", "Oracle-pose"},  # every controller's contour-distance targets
    }
    assert CONDITIONS[0].oracle_list(["Oracle-FTSMC", "Oracle-J"]) == ["Oracle-FTSMC", "Oracle-J"]
    result = run_evaluation(
        tmp_path / "results", objects=["ShapeServo/RigidBox-v1"], controllers=["FTSMC"], n_seeds=2, workers=1,
        oracle_every=5, progress=False, oracles=["Oracle-FTSMC"], features=["moments_reflection"], max_steps=12,
        jacobian_seeds=1,
    )  # fmt: skip
    assert {r["policy"] for r in result["rows"]} == {"FTSMC"}  # no Oracle-FTSMC on the reflection condition
    result = run_evaluation(
        tmp_path / "results", objects=["ShapeServo/RigidBox-v1"], controllers=["FTSMC"], n_seeds=2, workers=1,
        oracle_every=5, progress=False, oracles=["Oracle-FTSMC"], difficulties=["default"], features=["moments"],
        max_steps=12, jacobian_seeds=1,
    )  # fmt: skip
    rows = {(r["policy"], r["seed"]): r for r in result["rows"]}
    assert set(rows) == {("FTSMC", 1000), ("FTSMC", 1001), ("Oracle-FTSMC", 1000), ("Oracle-FTSMC", 1001)}
    assert rows["Oracle-FTSMC", 1000]["oracle"] is True
    measured = {seed: np.isfinite(rows["FTSMC", seed]["jacobian_error"]) for seed in (1000, 1001)}
    assert measured == {1000: True, 1001: False}  # the Jacobian error on the first jacobian_seeds seeds only


def test_run_evaluation_from_a_later_first_seed_replicates_on_other_reporting_tasks(tmp_path):
    kwargs = dict(
        objects=["ShapeServo/RigidBox-v1"], controllers=["FTSMC"], n_seeds=1, workers=1, oracle_every=5,
        progress=False, oracles=["Oracle-pose"], difficulties=["default"], features=["moments"], max_steps=8,
    )  # fmt: skip
    later = run_evaluation(tmp_path / "later", first_seed=30, jacobian_seeds=1, **kwargs)
    assert {(r["policy"], r["seed"]) for r in later["rows"]} == {("FTSMC", 1030), ("Oracle-pose", 1030)}
    assert np.isfinite([r["jacobian_error"] for r in later["rows"] if r["policy"] == "FTSMC"]).all()
    meta = json.loads((tmp_path / "later" / "run.json").read_text())
    assert meta["first_seed"] == 30 and meta["seeds"] == [1030] and meta["oracle_seeds"] == [1030]
    first = run_evaluation(tmp_path / "first", **kwargs)
    assert {r["seed"] for r in first["rows"]} == {1000}
    assert [r["initial_error"] for r in first["rows"]] != [r["initial_error"] for r in later["rows"]]  # other tasks
    with pytest.raises(ValueError, match="^n_seeds "):
        run_evaluation(tmp_path / "past", first_seed=999, **{**kwargs, "n_seeds": 2})  # 2000 is a tuning seed
    with pytest.raises(TypeError, match="^first_seed "):
        run_evaluation(tmp_path / "past", first_seed=True, **kwargs)
    assert not (tmp_path / "past").exists()


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"n_seeds": True}, TypeError, "n_seeds"),
        ({"n_seeds": 2.0}, TypeError, "n_seeds"),
        ({"n_seeds": 0}, ValueError, "n_seeds"),
        ({"n_seeds": 1001}, ValueError, "n_seeds"),
        ({"oracle_seeds": True}, TypeError, "oracle_seeds"),
        ({"oracle_seeds": 0}, ValueError, "oracle_seeds"),
        ({"jacobian_seeds": 0}, ValueError, "jacobian_seeds"),
        ({"jacobian_seeds": 1.0}, TypeError, "jacobian_seeds"),
        ({"oracle_every": -1}, ValueError, "oracle_every"),
        ({"oracle_every": 1.5}, TypeError, "oracle_every"),
        ({"workers": -1}, ValueError, "workers"),
        ({"workers": 2.0}, TypeError, "workers"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"progress": 0}, TypeError, "progress"),
        ({"controllers": [None]}, TypeError, "controllers"),
        ({"oracles": ["Oracle-j"]}, ValueError, "oracles"),
    ],
)
def test_run_evaluation_arguments_follow_the_rule(tmp_path, kwargs, error, name):
    with pytest.raises(error, match=f"^{name}"):
        run_evaluation(tmp_path / "results", **kwargs)
    assert not (tmp_path / "results").exists()  # checked before anything runs or is written


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: task_seeds(True), TypeError, "n"),
        (lambda: task_seeds(3.0), TypeError, "n"),
        (lambda: tuning_seeds(np.bool_(True)), TypeError, "n"),
        (lambda: tuning_seeds(-1), ValueError, "n"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, contour_every=True), TypeError, "contour_every"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, contour_every=0), ValueError, "contour_every"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, oracle_every=-1), ValueError, "oracle_every"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, oracle_every=2.0), TypeError, "oracle_every"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, max_steps=0), ValueError, "max_steps"),
        (lambda: run_episode(None, ZeroPolicy(), 1000, max_steps="10"), TypeError, "max_steps"),
        (lambda: make_policy("PID", None), ValueError, "name"),
        (lambda: make_policy(None, None), TypeError, "name"),
    ],
)
def test_harness_arguments_follow_the_rule(call, error, name):
    with pytest.raises(error, match=f"^{name} "):
        call()
    assert task_seeds(np.int64(2)) == [1000, 1001]


def test_targets_section_reports_worst_cell_and_misses():
    from baselines.suite import targets_section

    def row(cond, obj, pol, held, sat=0.0, dist=1.0):
        return {
            "condition": cond,
            "object": obj,
            "policy": pol,
            "held": held,
            "saturation_share": sat,
            "final_contour_distance": dist,
        }

    rows = [row("default", "A", "FTSMC", True) for _ in range(19)] + [row("default", "A", "FTSMC", False)]
    rows += [row("default", "B", "FTSMC", h, sat=0.2) for h in (True, False)]
    text = "\n".join(targets_section(rows, ["A", "B"], ["FTSMC"]))
    lines = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    ftsmc = lines["FTSMC holds >= 95% of the tasks of every object"]
    assert "**no**" in ftsmc and "FTSMC on B: 50%" in ftsmc and "1 of 2" in ftsmc  # A: 95% meets it
    sat = lines["<= 5% saturated steps after the first reach (median over episodes), every controller and object"]
    assert "**no**" in sat and "FTSMC on B: 20%" in sat
    assert not any(k.startswith("reflection") for k in lines)  # no rows of that condition: no line


def test_targets_section_applies_each_target_to_the_oracle_on_the_same_tasks():
    from baselines.suite import targets_section

    def row(obj, pol, held, sat=0.0):
        return {"condition": "default", "object": obj, "policy": pol, "held": held, "saturation_share": sat,
                "final_contour_distance": 1.0}  # fmt: skip

    rows = [row(o, "FTSMC", h) for o in ("A", "B") for h in (True, False)]
    rows += [row("A", "Oracle-J", True) for _ in range(4)] + [row("B", "Oracle-J", h, sat=0.3) for h in (True, False)]

    def lines_of(rows):
        text = "\n".join(targets_section(rows, ["A", "B"], ["FTSMC"]))
        return text, {line.split(" | ")[0].lstrip("| "): line.rstrip(" |") for line in text.splitlines()
                      if line.startswith("| ")}  # fmt: skip

    text, lines = lines_of(rows)
    assert "limit: an oracle on the same tasks" in text
    ftsmc = "FTSMC holds >= 95% of the tasks of every object"
    assert lines[ftsmc].endswith("Oracle-J†: 1 of 2 objects; misses B (worst 50%)")  # no Oracle-FTSMC: Oracle-J
    sat = "<= 5% saturated steps after the first reach (median over episodes), every controller and object"
    assert lines[sat].endswith("Oracle-J†: 1 of 2 objects; misses B (worst 30%)")
    # FTSMC's own law on the true Jacobian bounds FTSMC's targets when it ran; the others stay with Oracle-J
    _, lines = lines_of(rows + [row(o, "Oracle-FTSMC", True) for o in ("A", "B")])
    assert lines[ftsmc].endswith("Oracle-FTSMC†: 2 of 2 objects")
    assert lines["every controller holds >= 85% of the tasks of every object"].endswith(
        "Oracle-J†: 1 of 2 objects; misses B (worst 50%)"
    )
    # without oracle rows the table keeps its four columns
    plain = "\n".join(targets_section([r for r in rows if r["policy"] == "FTSMC"], ["A", "B"], ["FTSMC"]))
    assert "on the same tasks" not in plain
    assert all(line.count(" | ") == 3 for line in plain.splitlines() if line.startswith("| "))


def test_held_misses_section_reads_each_missed_cell_against_its_oracle():
    from baselines.suite import held_misses_section

    def rows_of(obj, pol, held, cond="default"):
        return [{"condition": cond, "difficulty": "default", "features": "moments", "env_id": obj, "seed": i,
                 "object": obj, "policy": pol, "held": h} for i, h in enumerate(held)]  # fmt: skip

    good, half = [True] * 20, [True, False] * 10
    rows = rows_of("A", "FTSMC", good) + rows_of("B", "FTSMC", half) + rows_of("C", "FTSMC", [True] * 17 + [False] * 3)
    rows += rows_of("A", "Oracle-FTSMC", good) + rows_of("B", "Oracle-FTSMC", good)
    rows += rows_of("C", "Oracle-FTSMC", [True] * 17 + [False] * 3)
    text = "\n".join(held_misses_section(rows, ["A", "B", "C"], ["FTSMC"]))
    lines = {(c[1], c[2], c[3]): c for c in (line.split(" | ") for line in text.splitlines() if line.startswith("| F"))}
    ftsmc = "| FTSMC holds >= 95% of the tasks of every object"
    # B: 10 of 20 against the oracle's 20 of 20, paired on the same tasks: a resolved gap, a resolved miss
    b = lines[("B", "FTSMC", "10/20 = 50% [29.9%, 70.1%] (miss resolved)")]
    assert b[0] == ftsmc and b[4] == "Oracle-FTSMC†: 20/20" and b[5].startswith("-50% [") and b[6] == "gap resolved |"
    # C: 85% misses 95%, and the oracle misses it on the same tasks as well: a limit
    c = lines[("C", "FTSMC", "17/20 = 85% [64.0%, 94.8%] (miss resolved)")]
    assert c[5] == "+0% [+0%, +0%] (n=20)" and c[6] == "limit |"
    assert not any(key[0] == "A" for key in lines)  # A meets every target
    # "every controller >= 85%" misses only B; with one task fewer lost by B the oracle cannot be told apart
    assert sum(1 for line in text.splitlines() if line.startswith("| every controller")) == 1
    rows_close = [r for r in rows if not (r["object"] == "B" and r["policy"] == "FTSMC")]
    rows_close += rows_of("B", "FTSMC", [True] * 18 + [False] * 2)
    close = "\n".join(held_misses_section(rows_close, ["A", "B", "C"], ["FTSMC"]))
    assert any(line.startswith(ftsmc + " | B |") and line.endswith("cannot separate |") for line in close.splitlines())
    assert "2 missed cells: 1 limit, 1 not separable from its oracle. 1 of the 2 rates lies wholly" in close
    # without an oracle there is no reading against it; nothing missed: no section
    alone = "\n".join(held_misses_section([r for r in rows if r["policy"] == "FTSMC"], ["A", "B", "C"], ["FTSMC"]))
    assert "no oracle ran" in alone
    assert held_misses_section(rows_of("A", "FTSMC", good), ["A"], ["FTSMC"]) == []


def test_every_controller_and_oracle_has_its_own_colour():
    """A policy without an entry would take a different fallback colour in every group of a figure."""
    from baselines import reporting

    names = [*CONTROLLERS, *ORACLES]
    assert all(n in reporting.POLICY_COLORS for n in names)
    assert len({reporting.POLICY_COLORS[n] for n in names}) == len(names)


def test_band_precision_sentence_reads_the_two_oracles_on_the_default_goals():
    from baselines.suite import band_precision_sentence, targets_section

    def row(obj, pol, dist, cond="default"):
        return {"condition": cond, "object": obj, "policy": pol, "held": True, "saturation_share": 0.0,
                "final_contour_distance": dist}  # fmt: skip

    rows = [row(o, "Oracle-FTSMC", d) for o, d in (("A", 4.0), ("B", 2.5))]
    rows += [row(o, "Oracle-J", d) for o, d in (("A", 1.0), ("B", 0.5))]
    text = band_precision_sentence(rows, ["A", "B"])
    assert "Oracle-FTSMC†, FTSMC's hold band on the true Jacobian, ends at a median final contour distance per " \
           "object of 2.5-4.0 px, at most 3 px on 1 of 2 objects" in text  # fmt: skip
    assert "Oracle-J†, which servos on below any band, 0.5-1.0 px, at most 3 px on 2 of 2 objects" in text
    assert "the price of the band" in text
    # the band meets the bound on as many objects as the band-free oracle: the sentence says so
    even = [r | {"final_contour_distance": 2.0} if r["policy"] == "Oracle-FTSMC" else r for r in rows]
    assert "the band does not cost the oracle its precision" in band_precision_sentence(even, ["A", "B"])
    # it reads the default goals only, and needs both oracles there
    assert band_precision_sentence([r | {"condition": "reflection"} for r in rows], ["A", "B"]) == ""
    assert band_precision_sentence([r for r in rows if r["policy"] == "Oracle-J"], ["A", "B"]) == ""
    rows += [row(o, "FTSMC", 5.0) for o in ("A", "B")]
    assert text in "\n".join(targets_section(rows, ["A", "B"], ["FTSMC"]))
    assert "The hold band and the precision" not in "\n".join(
        targets_section([r for r in rows if r["policy"] != "Oracle-FTSMC"], ["A", "B"], ["FTSMC"])
    )
