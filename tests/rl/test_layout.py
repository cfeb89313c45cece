"""Run folders: finding them and exporting the finished ones without their checkpoints."""

from baselines.rl.layout import EXPORTED, RunLayout, export_finished, find_runs


def _run(root, algo, obj, seed, finished):
    layout = RunLayout.of(root, algo, obj, seed)
    layout.checkpoint_dir.mkdir(parents=True)
    layout.monitor_dir.mkdir()
    layout.tb_dir.mkdir()
    for name in EXPORTED:
        if name != "final_model.zip" or finished:
            (layout.root / name).write_text(f"{algo} {obj} {seed} {name}")
    (layout.monitor_dir / "0.monitor.csv").write_text("r,l,t\n")
    for path in layout.checkpoint(1000):
        path.write_text("big")
    (layout.tb_dir / "events").write_text("tb")
    return layout


def test_export_copies_finished_runs_lean_and_refreshes_changed_files(tmp_path):
    src, dst = tmp_path / "runs", tmp_path / "docs"
    _run(src, "tqc_her", "RigidBox", 0, finished=True)
    _run(src, "sac_her", "RigidBox", 1, finished=False)  # still training: not exported
    exported = export_finished(src, dst)
    assert [r.root for r in exported] == [dst / "tqc_her" / "RigidBox" / "seed0"]
    assert [r.root for r in find_runs(dst)] == [dst / "tqc_her" / "RigidBox" / "seed0"]
    root = exported[0].root
    assert sorted(p.name for p in root.iterdir()) == sorted([*EXPORTED, "monitor"])
    assert (root / "monitor" / "0.monitor.csv").read_text() == "r,l,t\n"
    assert not (root / "checkpoints").exists() and not (root / "tb").exists()
    # a second export after the run's eval.csv grew replaces that file and keeps the rest
    (src / "tqc_her" / "RigidBox" / "seed0" / "eval.csv").write_text("more rows")
    export_finished(src, dst)
    assert (root / "eval.csv").read_text() == "more rows"
    assert (root / "config.json").read_text() == "tqc_her RigidBox 0 config.json"
