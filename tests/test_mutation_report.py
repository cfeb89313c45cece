"""scripts/mutation_report.py: what an incremental mutation run must refresh in mutants/ besides the .py files."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("mutation_report", ROOT / "scripts" / "mutation_report.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mutation_report"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_sync_data_files_copies_changed_package_data_and_leaves_code_and_the_rest(tmp_path, monkeypatch):
    mr = _load()
    src = tmp_path / "repo"
    (src / "pkg" / "sub").mkdir(parents=True)
    (src / "pkg" / "__pycache__").mkdir()
    (src / "pkg" / "table.json").write_text('{"new": 1}')
    (src / "pkg" / "sub" / "added.csv").write_text("a,b\n")
    (src / "pkg" / "same.txt").write_text("same")
    (src / "pkg" / "code.py").write_text("x = 2\n")
    (src / "pkg" / "__pycache__" / "code.cpython-311.pyc").write_bytes(b"\0")
    mutants = tmp_path / "mutants"
    (mutants / "pkg").mkdir(parents=True)
    (mutants / "pkg" / "table.json").write_text('{"old": 1}')
    (mutants / "pkg" / "same.txt").write_text("same")
    (mutants / "pkg" / "code.py").write_text("x = 1  # mutmut's own copy\n")
    monkeypatch.setattr(mr, "ROOT", src)
    monkeypatch.setattr(mr, "MUTANTS", mutants)
    monkeypatch.setattr(mr, "_config", lambda: {"source_paths": ["pkg"]})
    copied = mr.sync_data_files()
    assert sorted(p.relative_to(mutants).as_posix() for p in copied) == ["pkg/sub/added.csv", "pkg/table.json"]
    assert (mutants / "pkg" / "table.json").read_text() == '{"new": 1}'
    assert (mutants / "pkg" / "code.py").read_text() == "x = 1  # mutmut's own copy\n"  # mutmut regenerates code
    assert not (mutants / "pkg" / "__pycache__").exists()
    assert mr.sync_data_files() == []  # nothing left to refresh


def test_the_counts_keep_mutants_not_checked_apart_from_survivors():
    mr = _load()

    def mutant(status, equivalent=None, validation=False):
        return mr.Mutant("x", "m.py", status, None, validation=validation, equivalent=equivalent)

    mutants = [mutant("killed")] * 6 + [
        mutant("timeout"),
        mutant("survived"),
        mutant("survived", {"kind": "equivalent"}),
    ]
    mutants += [mutant("not checked")] * 3 + [mutant("not checked", validation=True)]
    c = mr._counts(mutants)
    assert (c["mutants"], c["killed"], c["timeout"], c["equivalent"]) == (12, 6, 1, 1)
    assert (c["survived"], c["core_not_checked"], c["not_checked"]) == (1, 3, 4)
    assert mr.kill_rate(c) == 7 / 8  # over the 8 checked and not judged equivalent
    row = mr._row("m", c).split(" | ")
    assert row[4:7] == ["1", "3", "1"]  # survived, not checked, equivalent
