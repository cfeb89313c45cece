"""The Ray backend (baselines/jobs.py, baselines/ray_study.py) on a local Ray with two CPUs: the same results as
the local backend, and a resumable RL study through Ray Tune. Needs the ``ray`` extra (CI installs it).

One Ray session serves the whole module (starting Ray costs seconds); the job runner and the study use a session
that is already running and leave it running.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from baselines import jobs, suite  # noqa: E402
from baselines.cli import main  # noqa: E402
from baselines.rl.layout import RunLayout, find_runs  # noqa: E402
from tests.test_jobs import fail_on_three, slow_square  # noqa: E402

#: Columns of metrics.csv that measure time, not the episode.
TIME_COLUMNS = {"wall_s", "cpu_s"}


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


def test_ray_results_equal_the_local_ones_in_job_order(ray_session):
    local = jobs.map_jobs(slow_square, range(6), workers=2, progress=False)
    assert jobs.map_jobs(slow_square, range(6), backend="ray", progress=False) == local == [x * x for x in range(6)]
    assert ray_session.is_initialized()  # the caller's session is left running
    with pytest.raises(KeyError, match="job 3"):
        jobs.map_jobs(fail_on_three, range(5), backend="ray", progress=False)


def _metrics(path):
    with open(path) as fh:
        return [{k: v for k, v in row.items() if k not in TIME_COLUMNS} for row in csv.DictReader(fh)]


def test_evaluate_on_ray_writes_the_same_metrics_as_the_local_run(ray_session, tmp_path, monkeypatch):
    # The feature-profile figure's t-SNE (in the driver, the same for both backends) is most of a tiny run's time.
    monkeypatch.setattr(suite, "embed", lambda features, seed=0: (np.asarray(features)[:, :2], "features 1-2"))
    grid = ["--objects", "RigidBox", "ElasticCable", "--controllers", "FTSMC", "RLS", "--oracles", "Oracle-pose",
            "--seeds", "2", "--oracle-seeds", "1", "--max-steps", "25", "--difficulties", "default",
            "--features", "moments", "--oracle-every", "0", "--workers", "2", "--no-progress"]
    assert main(["evaluate", *grid, "--out", str(tmp_path / "local")]) == 0
    assert main(["evaluate", *grid, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    local, on_ray = _metrics(tmp_path / "local" / "metrics.csv"), _metrics(tmp_path / "ray" / "metrics.csv")
    assert len(local) == 2 * 2 * 2 + 2 * 1  # objects x controllers x seeds, + the oracle's
    assert on_ray == local  # every column of every row, in the same order
    assert json.loads((tmp_path / "ray" / "run.json").read_text())["backend"] == "ray"
    for name in ("table_RigidBox.md", "table_ElasticCable.md"):
        assert (tmp_path / "ray" / name).read_text() == (tmp_path / "local" / name).read_text(), name


def test_the_study_on_ray_tune_trains_each_run_then_restores_and_reruns_only_the_failed_one(
    ray_session, tmp_path, capsys
):
    runs = tmp_path / "runs"
    study = ["study", "--algos", "sac", "--objects", "RigidBox", "--seeds", "2", "--steps", "120", "--jobs", "2",
             "--out", str(runs), "--eval-freq", "0", "--eval-seeds", "1", "--backend", "ray"]
    layouts = [RunLayout.of(runs, "sac", "RigidBox", seed) for seed in (0, 1)]
    layouts[1].root.mkdir(parents=True)
    layouts[1].final_model.write_bytes(b"")  # not a run: `shapeservo train` refuses the folder, the trial fails
    with pytest.raises(SystemExit, match="1 run"):
        main(study)
    out = capsys.readouterr().out
    assert "seed 0: ok" in out and "seed 1: FAILED (exit 1)" in out, out
    assert "already holds a run" in (layouts[1].root / "train.log").read_text()
    experiments = list((runs / "_ray_tune").glob("study-*"))
    assert len(experiments) == 1 and len(list(experiments[0].glob("sac-RigidBox-seed*"))) == 2

    layouts[1].final_model.unlink()
    main(study)  # the same study again: Tuner.restore reruns the failed trial only
    out = capsys.readouterr().out
    assert "restored the Ray Tune experiment" in out and "seed 0: ok" in out and "seed 1: ok" in out, out
    for seed, layout in enumerate(layouts):
        info = json.loads(layout.train_info.read_text())
        assert layout.final_model.stat().st_size > 0 and info["timesteps"] >= 120
        assert len(info["segments"]) == 1  # seed 0 was not trained again
        assert json.loads(layout.config.read_text())["seed"] == seed
        assert "final model:" in (layout.root / "train.log").read_text()
    assert find_runs(runs) == layouts  # the Tune experiment is not a run folder


def test_a_changed_grid_or_budget_is_a_new_tune_experiment():
    from baselines.ray_study import experiment_name

    args = {"out": "/runs", "steps": 120, "eval_freq": 0, "eval_seeds": 1}
    grid = [("sac", "RigidBox", 0), ("sac", "RigidBox", 1)]
    assert experiment_name(grid, args) == experiment_name(list(grid), dict(args))
    assert experiment_name(grid, args) != experiment_name(grid[:1], args)
    assert experiment_name(grid, args) != experiment_name(grid, {**args, "steps": 121})
