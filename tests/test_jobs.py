"""The job runner (baselines/jobs.py) on its local backend, its argument checks and the --backend options; the Ray
backend is tested in tests/test_ray_backend.py.
"""

from __future__ import annotations

import sys
import time

import pytest

from baselines import jobs
from baselines.cli import main


def slow_square(x: int) -> int:
    time.sleep(0.05 * (3 - x % 4))  # later jobs finish first
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise KeyError(f"job {x}")
    return x


def test_local_results_come_in_job_order():
    assert jobs.map_jobs(slow_square, range(8), workers=2, progress=False) == [x * x for x in range(8)]
    assert jobs.map_jobs(slow_square, [], workers=2, progress=False) == []


def test_local_progress_bar_counts_the_jobs(capsys):
    assert jobs.map_jobs(slow_square, [1, 2], workers=2, desc="squares") == [1, 4]
    err = capsys.readouterr().err
    assert "squares: 100%" in err and "2/2" in err


def test_a_failing_job_raises_its_own_exception():
    with pytest.raises(KeyError, match="job 3"):
        jobs.map_jobs(fail_on_three, range(5), workers=2, progress=False)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"backend": "dask"}, ValueError, "^backend must be one of"),
        ({"backend": None}, TypeError, "^backend"),
        ({"address": "auto"}, ValueError, "^address is for the Ray backend"),
        ({"backend": "ray", "address": ""}, ValueError, "^address must be a Ray address"),
        ({"backend": "ray", "address": 6379}, TypeError, "^address"),
        ({"workers": -1}, ValueError, "^workers"),
        ({"workers": 2.0}, TypeError, "^workers"),
        ({"progress": 1}, TypeError, "^progress"),
    ],
)
def test_arguments_are_checked_before_any_job_runs(kwargs, error, match):
    with pytest.raises(error, match=match):
        jobs.map_jobs(fail_on_three, [3], **kwargs)


def test_the_ray_backend_without_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as after an install without the `ray` extra
    with pytest.raises(SystemExit, match=r"'ray' extra: pip install -e \"\.\[ray\]\""):
        jobs.map_jobs(fail_on_three, [1], backend="ray", progress=False)
    with pytest.raises(SystemExit, match="'ray' extra"):
        jobs.import_ray()


@pytest.mark.parametrize("command", ["evaluate", "study"])
def test_address_without_the_ray_backend_is_a_usage_error(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--address", "auto"])
    assert exc.value.code == 2
    assert "--address names a Ray cluster: it needs --backend ray" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["evaluate", "study"])
def test_an_unknown_backend_is_a_usage_error(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--backend", "dask"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--backend" in err and "'dask'" in err and "'ray'" in err


def test_evaluate_and_study_on_ray_without_ray_name_the_extra_before_writing(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)
    for command in (["evaluate", "--objects", "RigidBox", "--seeds", "1"], ["study", "--seeds", "1"]):
        with pytest.raises(SystemExit, match="'ray' extra"):
            main([*command, "--backend", "ray", "--out", str(tmp_path / command[0])])
        assert not (tmp_path / command[0]).exists(), command
