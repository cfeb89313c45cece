"""The benchmark's report layout (the timings themselves are measured by scripts/benchmark.py, never here)."""

from baselines.benchmarking import WORKERS, markdown


def stat(x):
    return {"median": x, "min": 0.9 * x, "max": 1.1 * x, "n": 3}


def test_markdown_has_every_table_and_the_bound():
    env_id = "ShapeServo/ElasticCable-v0"
    timeline = dict.fromkeys(("main_send", "to_worker", "worker_step", "worker_reply", "main_collect"), 10.0)
    results = {
        "machine": "test machine",
        "load_at_start": 0.25,
        "envs": {env_id: {"image_steps_per_s": stat(2000), "geometric_steps_per_s": stat(2500),
                          "reset_ms": stat(30)}},
        "vector": {
            "env_id": env_id, "single": 1800.0, "parallel_efficiency": stat(1.97),
            "independent": {"total": 3500.0, "per_process": [1750.0, 1750.0]},
            "rates": {name: {**stat(1000), "speedup": 1000 / 1800}
                      for name in ["sync"] + ["async" if w == "default" else f"async, {w}" for w in WORKERS]},
            "timeline_us": {w: {**timeline, "vector_step": 900.0, "single_step": 500.0}
                            for w in ("default", "pinned+spin")},
        },
        "predict_ms": {"FTSMC": stat(0.08)},
        "breakdown_us": {env_id: dict.fromkeys(("physics", "outline", "contour+features", "features",
                                                "contour_distance", "step"), 100.0)},
        "evaluation_s": stat(80.0),
    }
    text = markdown(results)
    for needle in ("test machine", "Load average (1 min) when the benchmark started: 0.25",
                   f"| {env_id} | 2000 (1800-2200) | 2500 (2250-2750) | 30.0 (27.0-33.0) |",
                   "reach 3500 in total (1.94x)", "| async, pinned+spin | 1000 (900-1100) | 0.56x |",
                   "| pinned+spin | 10 | 10 | 10 | 10 | 10 | 900 | 500 |", "| FTSMC | 0.080", "80 s"):
        assert needle in text, needle
