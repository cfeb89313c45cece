"""The text half of the reporting kit: Markdown tables, the pieces every generated page repeats, the machine.

Every report of :mod:`baselines` writes its tables with :func:`md_table`, states where its numbers come from with
:func:`generated_by` / :func:`run_line`, and names the machine with :func:`machine_description`. Nothing here
imports matplotlib or NumPy (the figures are :mod:`baselines.reporting`'s), so a command that only prints a table
does not need the plotting extra.

    >>> print(md_table(["policy", "held"], [["FTSMC", "97%"], ["RLS", "90%"]], align="lr"))
    | policy | held |
    |:---|---:|
    | FTSMC | 97% |
    | RLS | 90% |
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = [
    "ALIGNMENTS",
    "generated_by",
    "machine_description",
    "md_table",
    "rate_cell",
    "run_line",
    "run_stamp",
]

#: The alignment codes of :func:`md_table` and the separator cell each one writes.
ALIGNMENTS: dict[str | None, str] = {None: "---", "": "---", " ": "---", "l": ":---", "c": ":---:", "r": "---:"}


def _cell(value: object, row: int | str, column: int) -> str:
    text = str(value)
    if "\n" in text or "\r" in text:
        raise ValueError(f"md_table: {row}, column {column} has a line break: {text!r}")
    return text.replace("|", "\\|")


def _separator(align: str | Sequence[str | None] | None, width: int) -> str:
    if align is None:
        codes: list[str | None] = [None] * width
    else:
        if not isinstance(align, (str, Sequence)):
            raise TypeError(f"md_table: align must be a str or a sequence of codes, got {type(align).__name__}")
        codes = list(align)
        if len(codes) != width:
            raise ValueError(f"md_table: align has {len(codes)} codes for {width} columns: {align!r}")
    cells = []
    for i, code in enumerate(codes):
        if code not in ALIGNMENTS:
            raise ValueError(f"md_table: align code {code!r} of column {i} is not one of l, c, r or None")
        cells.append(ALIGNMENTS[code])
    return "|" + "|".join(cells) + "|"


def md_table(
    header: Sequence[object],
    rows: Iterable[Sequence[object]],
    align: str | Sequence[str | None] | None = None,
) -> str:
    r"""A Markdown (GitHub) table: the header line, the alignment line, one line per row; no trailing newline.

    Every cell is written as ``str(cell)`` with ``|`` escaped as ``\|`` (so that a cell cannot split its row);
    format numbers before passing them.

    Args:
        header: The column titles (at least one).
        rows: The rows, each with one cell per column (None or empty: the table is its header).
        align: One code per column, ``"l"``, ``"c"``, ``"r"`` or None, ``""`` or ``" "`` (the renderer's default,
            ``---``), as a sequence or a str such as ``"lrr"`` or ``" rr"``; None: every column the default.

    Returns:
        The table's lines joined by ``"\n"``.

    Raises:
        TypeError: ``header`` or a row is a str (not a sequence of cells), or ``align`` is not a str or sequence.
        ValueError: no column, a row with another number of cells than the header (the message names the row,
            counting from 0), a cell with a line break, or a bad alignment code.
    """
    if isinstance(header, str) or not isinstance(header, Sequence):
        raise TypeError(f"md_table: header must be a sequence of titles, got {type(header).__name__}")
    width = len(header)
    if width == 0:
        raise ValueError("md_table: the header has no column")
    lines = ["| " + " | ".join(_cell(h, "the header", j) for j, h in enumerate(header)) + " |"]
    lines.append(_separator(align, width))
    for i, row in enumerate(() if rows is None else rows):
        if isinstance(row, str) or not isinstance(row, Sequence):
            raise TypeError(f"md_table: row {i} must be a sequence of cells, got {type(row).__name__}: {row!r}")
        if len(row) != width:
            raise ValueError(f"md_table: row {i} has {len(row)} cells, the header {width}: {list(row)!r}")
        lines.append("| " + " | ".join(_cell(c, f"row {i}", j) for j, c in enumerate(row)) + " |")
    return "\n".join(lines)


def rate_cell(hits: int, n: int) -> str:
    """A rate with its count, ``"90% (27/30)"``; ``"—"`` when there is no episode (``n == 0``)."""
    return "—" if n == 0 else f"{hits / n:.0%} ({hits}/{n})"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else ``platform.processor()`` or the architecture."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_description(*packages: str) -> str:
    """One line: CPU model (:func:`cpu_model`), core count, Python version, then the version of
    each distribution in ``packages`` (e.g. ``machine_description("torch", "stable-baselines3")``).

    The one description of the machine in every output of the project (benchmarks, evaluation, training, reports).
    """
    parts = [cpu_model(), f"{os.cpu_count()} cores", f"Python {platform.python_version()}"]
    for name in packages:
        try:
            parts.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            parts.append(f"{name} not installed")
    return ", ".join(parts)


def run_stamp(n_seeds: int, seeds: Sequence[int], tuning_seed_base: int) -> dict[str, Any]:
    """The seeds, machine and date of a study's ``run.json``, in the order the studies write them.

    ``{"n_seeds", "seeds", "tuning_seed_base", "machine", "date_utc"}``; ``date_utc`` is the time of the call
    (``"2026-12-15 10:12 UTC"``).
    """
    return {
        "n_seeds": n_seeds,
        "seeds": seeds,
        "tuning_seed_base": tuning_seed_base,
        "machine": machine_description(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def run_line(meta: Mapping[str, Any]) -> str:
    """``"N episodes in T s with W workers on MACHINE"`` from a run's ``run.json``.

    Reads its ``episodes``, ``wall_s``, ``workers`` and ``machine``.
    """
    return f"{meta['episodes']} episodes in {meta['wall_s']:.0f} s with {meta['workers']} workers on {meta['machine']}"


def generated_by(command: str, meta: Mapping[str, Any], episodes_detail: str = "", wall_detail: str = "") -> str:
    """The first line of a generated page: the command, the machine, the date, the episodes and the wall time.

    ``meta``: the run's ``run.json`` (``machine``, ``date_utc``, ``episodes``, ``wall_s``, ``workers``);
    ``episodes_detail``: text after the episode count, e.g. ``" (6 tasks x 4 feature sets x 4 controllers)"``;
    ``wall_detail``: text after the wall time, e.g. ``" (7.9 min)"``.
    """
    return (
        f"Generated by `{command}` on {meta['machine']}, {meta['date_utc']}: {meta['episodes']} episodes"
        f"{episodes_detail} in {meta['wall_s']:.0f} s wall time{wall_detail} with {meta['workers']} workers. "
        "Do not edit by hand: rerun the command."
    )
