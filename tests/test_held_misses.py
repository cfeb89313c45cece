"""The misses pooled over several runs: the rows read back, one episode per task, the table over all the tasks."""

import csv

import pytest

from baselines.held_misses import main, misses_markdown, pooled_rows


def _run(first_seed, ftsmc, oracle, obj="NHBeam"):
    """One run's rows as ``metrics.csv`` has them (strings): FTSMC and Oracle-FTSMC on the same seeds."""
    rows = []
    for policy, held in (("FTSMC", ftsmc), ("Oracle-FTSMC", oracle)):
        for i, h in enumerate(held):
            rows.append({"condition": "default", "difficulty": "default", "features": "moments",
                         "env_id": f"ShapeServo/{obj}-v1", "object": obj, "policy": policy,
                         "seed": str(first_seed + i), "held": str(h)})  # fmt: skip
    return rows


def test_pooling_reads_held_and_refuses_an_episode_twice():
    a = _run(1000, [True, False], [True, True])
    rows = pooled_rows([a, _run(1030, [True], [False])])
    assert len(rows) == 6 and all(isinstance(r["held"], bool) for r in rows)
    assert [r["held"] for r in rows if r["policy"] == "FTSMC"] == [True, False, True]
    with pytest.raises(ValueError, match="appears twice"):
        pooled_rows([a, a])
    with pytest.raises(ValueError, match="held must be True or False"):
        pooled_rows([[{**a[0], "held": "1"}]])


def test_two_sets_that_each_cannot_separate_resolve_a_gap_together():
    # 4 tasks: FTSMC holds 2 where its own law on the true Jacobian holds 4, too few tasks to tell them apart
    one = _run(1000, [True, False, False, True], [True] * 4)
    alone = misses_markdown(pooled_rows([one]))
    assert "| NHBeam | FTSMC | 2/4 = 50%" in alone and "-50% [-100%, +0%] (n=4) | cannot separate |" in alone
    # the every-controller target is bounded by Oracle-J, which did not run
    assert "2 missed cells: 1 not separable from its oracle, 1 without an oracle" in alone
    # six such runs of other tasks: the same rates, and the gap is resolved over the 24 tasks
    more = [_run(1000 + 4 * k, [True, False, True, False], [True] * 4) for k in range(1, 6)]
    both = misses_markdown(pooled_rows([one, *more]))
    assert "| NHBeam | FTSMC | 12/24 = 50% [31.4%, 68.6%] (miss resolved)" in both and "Oracle-FTSMC†: 24/24" in both
    assert "2 missed cells: 1 resolved gap, 1 without an oracle. 2 of the 2 rates lie wholly" in both
    assert misses_markdown(pooled_rows([_run(1000, [True] * 3, [True] * 3)])) == "No cell misses a held-rate target."


def test_main_reads_the_csv_files(tmp_path, capsys):
    paths = []
    for k, rows in enumerate((_run(1000, [True, False], [True, True]), _run(1030, [False, False], [True, True]))):
        path = tmp_path / f"run{k}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        paths.append(str(path))
    main(paths)
    out = capsys.readouterr().out
    assert out.startswith("8 episodes of 2 runs, 4 tasks (condition, object, seed).")
    assert "| NHBeam | FTSMC | 1/4 = 25%" in out and "Oracle-FTSMC†: 4/4" in out
