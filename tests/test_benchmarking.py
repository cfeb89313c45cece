"""The benchmark's report layout (the timings themselves are measured by scripts/benchmark.py, never here)."""

from baselines.benchmarking import VECTOR_ROWS, markdown


def stat(x):
    return {"median": x, "min": 0.9 * x, "max": 1.1 * x, "n": 3}


def test_markdown_has_every_table_and_the_bound():
    env_id = "ShapeServo/ElasticCable-v0"
    timeline = dict.fromkeys(("main_send", "to_worker", "worker_step", "worker_reply", "main_collect"), 10.0)
    results = {
        "machine": "test machine",
        "load_at_start": 0.25, "rounds": 3, "host_check": {"start": 1.98, "end": 1.5},
        "envs": {env_id: {"image_steps_per_s": stat(2000), "geometric_steps_per_s": stat(2500),
                          "reset_ms": stat(30)}},
        "vector": {
            "env_id": env_id, "single": 1800.0, "parallel_efficiency": stat(1.97),
            "independent": {"total": 3500.0, "per_process": [1750.0, 1750.0]}, "lockstep_bound": 1.87,
            "rates": {name: {**stat(1000), "serial": 1600.0, "speedup": 1000 / 1600} for name, *_ in VECTOR_ROWS},
            "timeline_us": {w: {**timeline, "vector_step": 900.0, "single_step": 500.0}
                            for w in ("default", "pinned+spin")},
            "lockstep_us": {"before": 20.0, "to_worker": 30.0, "env0_step": 520.0, "worker_step": 530.0,
                            "slower_step": 560.0, "after": 60.0, "vector_step": 640.0, "single_step": 470.0},
        },
        "predict_ms": {"FTSMC": stat(0.08)},
        "breakdown_us": {env_id: dict.fromkeys(("physics", "outline", "contour+features", "features",
                                                "contour_distance", "step"), 100.0)},
        "evaluation_s": stat(80.0),
    }
    text = markdown(results)
    for needle in ("test machine", "pool 3 rounds of repeats", "1.98 at the start, 1.50 at the end",
                   "Load average (1 min) when the benchmark started: 0.25",
                   f"| {env_id} | 2000 (1800-2200) | 2500 (2250-2750) | 30.0 (27.0-33.0) |",
                   "reach 3500 in total (1.94x", "Lockstep bound: 1.87x",
                   "| async, pinned+spin | 1000 (900-1100) | 1600 | 0.62x |",
                   "| ShapeServoVectorEnv | 1000 (900-1100) | 1600 | 0.62x |",
                   "| ShapeServoVectorEnv | 20 | 30 | 520 | 530 | 560 | 60 | 640 | 470 |",
                   "| pinned+spin | 10 | 10 | 10 | 10 | 10 | 900 | 500 |", "| FTSMC | 0.080", "80 s"):
        assert needle in text, needle
