"""Tables and figures of an evaluation: CSV, per-object Markdown tables and PNGs.

Tables lead with the success words of :mod:`shapeservo_gym.metrics` (*held* first, then *reached*), the
final contour distance to the goal (median, p90), the mirror-end rate, the saturation share after the
first reach and the last entry time, then the paper's indices (Fig. 13/17: T_max, t_d, t_s, IAE) and the
Jacobian error. Privileged policies (oracles, :data:`baselines.controllers.oracles.ORACLES`) are marked
with a dagger and listed after the others. Figures: ``||e1||`` and velocity curves (Fig. 5/15), contour
trajectories (Fig. 6/10: initial black, intermediate green, target red), the final contours of one task
per object, held rate and final contour distance per object and policy, and feature profiles with a 2-D
embedding of 100 shapes (Fig. 41/44).

With :mod:`baselines.markdown` (the table writer, the page stamp and the machine line, which need no matplotlib)
this is the reporting kit of every study: :func:`aggregate`, :func:`column_stats`, :func:`format_cell` and
:func:`rate_cell` for the cells (:func:`finite_values` for the raw values), :func:`write_csv` and
:func:`write_run_json` for the files.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from matplotlib.figure import Figure  # figures without pyplot: importing this module leaves the backend alone

from baselines.markdown import md_table
from baselines.markdown import rate_cell as md_rate_cell

#: Marks a privileged policy (an oracle) in tables and figures.
ORACLE_MARK = "†"


def subplots(*args: Any, figsize: tuple[float, float], **kwargs: Any) -> tuple[Figure, Any]:
    """``matplotlib.pyplot.subplots`` without pyplot: a :class:`~matplotlib.figure.Figure` and its axes.

    The figure belongs to no pyplot figure manager (nothing to close) and ``fig.savefig`` renders it with the
    Agg canvas of the file's format, whatever the process's backend is: no module of :mod:`baselines` selects a
    backend.
    """
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)

#: Columns of the per-object table: (row key, header, format, aggregate). Aggregates: ``rate`` (mean of a
#: 0/1 column), ``mean`` (mean ± std, with the count when not every episode has a value), ``median``,
#: ``p90`` (90th percentile).
TABLE_COLUMNS = (
    ("held", "held", "{:.0%}", "rate"),
    ("reached", "reached", "{:.0%}", "rate"),
    ("final_contour_distance", "contour dist. median (px)", "{:.1f}", "median"),
    ("final_contour_distance", "contour dist. p90 (px)", "{:.1f}", "p90"),
    ("mirror_end", "mirror end", "{:.0%}", "rate"),
    ("saturation_share", "saturated after reach (median)", "{:.0%}", "median"),
    ("last_entry_time", "last entry (s)", "{:.2f}", "mean"),
    ("T_max", "T_max (steps)", "{:.0f}", "mean"),
    ("t_d", "t_d (s)", "{:.2f}", "mean"),
    ("t_s", "t_s (s)", "{:.2f}", "mean"),
    ("IAE", "IAE", "{:.3f}", "mean"),
    ("jacobian_error", "Jacobian rel. error", "{:.2f}", "mean"),
)
#: Every column :func:`aggregate` summarises: the table's and those other reports read (``success``,
#: the alias of ``reached``, and ``final_error``, in :mod:`baselines.rl.report`).
AGGREGATE_COLUMNS = tuple(dict.fromkeys([c[0] for c in TABLE_COLUMNS] + ["success", "final_error", "min_error"]))
POLICY_COLORS = {
    "RLS": "tab:blue", "LKF": "tab:orange", "LSMC": "tab:green", "FTSMC": "tab:red",
    "PPO": "tab:purple", "SAC": "tab:brown", "TD3": "tab:pink", "SAC+HER": "tab:olive",
    "TQC+HER": "tab:cyan",
    "Oracle-J": "0.25", "Oracle-pose": "0.6", "Oracle-FTSMC": "#8b1a1a",
}


@contextmanager
def temporary_colors(added: dict[str, str]):
    """``added`` (label -> colour) in :data:`POLICY_COLORS` for the duration of a plot, then removed."""
    POLICY_COLORS.update(added)
    try:
        yield added
    finally:
        for label in added:
            POLICY_COLORS.pop(label, None)


class ColumnStats(NamedTuple):
    """One column over the episodes of a group: ``[0]`` is the mean (the rate for a 0/1 column)."""

    mean: float
    std: float
    count: int  #: episodes with a finite value
    median: float
    p90: float


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """All per-episode metrics, one row per (condition, object, policy, seed)."""
    keys = sorted({k for row in rows for k in row})
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def write_run_json(meta: dict[str, Any], out: Path) -> None:
    """``out/run.json``: what a run did (command, seeds, machine, date, timing), indented JSON."""
    (out / "run.json").write_text(json.dumps(meta, indent=2))


def _value(v: Any) -> float:
    if v is None or v == "":
        return math.nan
    if isinstance(v, str):
        return {"true": 1.0, "false": 0.0}.get(v.lower(), math.nan) if not _is_number(v) else float(v)
    return float(v)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def finite_values(values: list[Any]) -> np.ndarray:
    """The finite values as a float array: None, "", NaN and inf left out, bools and their CSV text as 0/1."""
    arr = np.array([_value(v) for v in values], dtype=float)
    return arr[np.isfinite(arr)]


def column_stats(values: list[Any]) -> ColumnStats:
    """:class:`ColumnStats` of the finite values (None, "", NaN and inf are left out; bools count 0/1)."""
    vals = finite_values(values)
    if not len(vals):
        return ColumnStats(math.nan, 0.0, 0, math.nan, math.nan)
    return ColumnStats(
        float(vals.mean()), float(vals.std()), len(vals), float(np.median(vals)), float(np.percentile(vals, 90))
    )


def is_oracle_row(row: dict[str, Any]) -> bool:
    """The row's ``oracle`` column (a bool, or its CSV text)."""
    v = row.get("oracle", False)
    return v.lower() == "true" if isinstance(v, str) else bool(v)


def aggregate(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """(env_id, policy) -> column -> :class:`ColumnStats` over seeds, plus ``n`` and ``oracle``.

    Give it the rows of one condition (difficulty, feature set): it groups by object and policy only.
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["env_id"], row["policy"])].append(row)
    out = {}
    for key, group in groups.items():
        stats: dict[str, Any] = {col: column_stats([r.get(col) for r in group]) for col in AGGREGATE_COLUMNS}
        stats["n"] = ColumnStats(float(len(group)), 0.0, len(group), float(len(group)), float(len(group)))
        stats["oracle"] = any(is_oracle_row(r) for r in group)
        out[key] = stats
    return out


def policy_label(policy: str, oracle: bool) -> str:
    """``"Oracle-J†"`` for an oracle, the name otherwise."""
    return f"{policy}{ORACLE_MARK}" if oracle else policy


def order_policies(policies: list[str], oracles: set[str] | frozenset[str]) -> list[str]:
    """The given order, oracles moved after the others."""
    return [p for p in policies if p not in oracles] + [p for p in policies if p in oracles]


def format_cell(s: ColumnStats, fmt: str, agg: str, n: int) -> str:
    """One table cell (see :data:`TABLE_COLUMNS`); "—" when no episode has a value."""
    if s.count == 0:
        return "—"
    extra = "" if s.count == n else f" ({s.count}/{n})"
    if agg == "rate":
        return fmt.format(s.mean) + extra
    if agg == "median":
        return fmt.format(s.median) + extra
    if agg == "p90":
        return fmt.format(s.p90) + extra
    return f"{fmt.format(s.mean)} ± {fmt.format(s.std)}{extra}"


def markdown_table(env_id: str, stats: dict, policies: list[str]) -> str:
    """The per-object table (:data:`TABLE_COLUMNS`), one row per policy, oracles last and marked †.

    Rates over all episodes; medians and p90 over the episodes with a value; mean ± std for the rest
    (t_d, t_s, last entry over the episodes where they exist: the count is given when not all).
    """
    present = [p for p in policies if (env_id, p) in stats]
    oracles = {p for p in present if stats[(env_id, p)].get("oracle")}
    rows = []
    for policy in order_policies(present, oracles):
        s = stats[(env_id, policy)]
        n = s["n"].count
        cells = [format_cell(s[col], fmt, agg, n) for col, _, fmt, agg in TABLE_COLUMNS]
        rows.append([policy_label(policy, policy in oracles), *cells])
    return md_table(["policy", *(c[1] for c in TABLE_COLUMNS)], rows)


def rate_cell(rows: list[dict[str, Any]], key: str) -> str:
    """The rate of the 0/1 column ``key`` over the rows that have a value, with its count: ``"90% (27/30)"``."""
    vals = finite_values([r.get(key) for r in rows])
    return md_rate_cell(int(vals.sum()), len(vals))


def _style(policy: str, oracle: bool) -> dict[str, Any]:
    return {"color": POLICY_COLORS.get(policy), "ls": "--" if oracle else "-"}


def plot_error_curves(env_id: str, episodes: dict[str, dict], path: Path) -> None:
    """Fig. 5/15: ||e1|| of each policy (top; oracles dashed, marked †) and its velocity commands (bottom)."""
    policies = list(episodes)
    fig, axes = subplots(
        2, max(1, len(policies)), figsize=(3.6 * max(1, len(policies)), 6.0), squeeze=False
    )
    gs = axes[0, 0].get_gridspec()
    for ax in axes[0, :]:
        ax.remove()
    top = fig.add_subplot(gs[0, :])
    for policy, ep in episodes.items():
        t = np.arange(len(ep["errors"])) * ep["dt"]
        oracle = bool(ep.get("oracle"))
        top.semilogy(t, np.maximum(ep["errors"], 1e-4), label=policy_label(policy, oracle), **_style(policy, oracle))
    top.axhline(ep["tolerance"], color="k", ls="--", lw=0.8, label="success tolerance")
    top.set_xlabel("time (s)")
    top.set_ylabel("||e1||")
    top.set_title(f"{env_id}: shape error (seed {ep['seed']})")
    top.legend(ncol=5, fontsize=8)
    labels = ["vx1", "vy1", "w1", "vx2", "vy2", "w2"]
    for ax, (policy, ep) in zip(axes[1, :], episodes.items()):
        v = ep["velocities"]
        t = np.arange(len(v)) * ep["dt"]
        for j in range(6):
            ax.plot(t, v[:, j], lw=0.9, label=labels[j], ls="-" if j % 3 < 2 else ":")
        ax.set_title(f"{policy_label(policy, bool(ep.get('oracle')))}: velocity u")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("m/s, rad/s")
    axes[1, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_contour_trajectories(
    env_id: str, episodes: dict[str, dict], path: Path, image_size=(640, 480)
) -> None:
    """Fig. 6/10: contours over an episode, initial black, intermediate green, target red."""
    policies = list(episodes)
    fig, axes = subplots(1, len(policies), figsize=(3.8 * len(policies), 3.4), squeeze=False)
    for ax, (policy, ep) in zip(axes[0], episodes.items()):
        contours = ep["contours"]
        for c in contours[1:-1]:
            ax.plot(*np.vstack([c, c[:1]]).T, color="tab:green", lw=0.5, alpha=0.6)
        ax.plot(*np.vstack([contours[-1], contours[-1][:1]]).T, color="darkgreen", lw=1.2)
        ax.plot(*np.vstack([contours[0], contours[0][:1]]).T, color="k", lw=1.4)
        g = ep["goal_contour"]
        ax.plot(*np.vstack([g, g[:1]]).T, color="red", lw=1.4, ls="--")
        allpts = np.vstack(contours + [g])
        lo, hi = allpts.min(axis=0) - 15, allpts.max(axis=0) + 15
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(hi[1], lo[1])  # image v points down
        ax.set_aspect("equal")
        ax.set_title(f"{policy_label(policy, bool(ep.get('oracle')))} ({_status(ep)}, {ep['steps']} steps)", fontsize=9)
        ax.set_xlabel("u (px)")
    axes[0, 0].set_ylabel("v (px)")
    fig.suptitle(f"{env_id}: initial (black), intermediate (green), target (red dashed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _status(ep: dict[str, Any]) -> str:
    """``held`` / ``reached`` / the failure / ``not reached`` of an episode's curves."""
    if ep.get("failure"):
        return str(ep["failure"])
    if ep.get("held"):
        return "held"
    return "reached, not held" if ep.get("reached", ep.get("success")) else "not reached"


def _closed(c: np.ndarray) -> np.ndarray:
    return np.vstack([c, c[:1]]).T


def plot_final_contours(
    episodes: dict[str, dict[str, dict]], path: Path, title: str = "", mirror: bool = False
) -> None:
    """The final contour of each policy (green) against the target (red dashed) and the start (black).

    ``episodes``: object name -> policy -> curves of one task (:meth:`EpisodeRecord.curves`); one row of
    panels per object, one column per policy (oracles marked †). ``mirror``: also the goal's mirror image
    (:func:`shapeservo_gym.features.mirror_contour`, grey dotted), the twin the paper's features cannot
    tell from the goal. Each panel's title gives the outcome and the final contour distance.
    """
    from shapeservo_gym.features import mirror_contour

    objects = list(episodes)
    policies = list(dict.fromkeys(p for eps in episodes.values() for p in eps))
    oracles = {p for eps in episodes.values() for p, ep in eps.items() if ep.get("oracle")}
    policies = order_policies(policies, oracles)
    fig, axes = subplots(
        max(1, len(objects)), max(1, len(policies)),
        figsize=(2.6 * max(1, len(policies)), 1.9 * max(1, len(objects))), squeeze=False,
    )
    for i, obj in enumerate(objects):
        for j, policy in enumerate(policies):
            ax = axes[i, j]
            ep = episodes[obj].get(policy)
            if ep is None:
                ax.axis("off")
                continue
            start, final, goal = ep["contours"][0], ep["contours"][-1], ep["goal_contour"]
            shown = [start, final, goal]
            if mirror:
                twin = mirror_contour(goal)
                shown.append(twin)
                ax.plot(*_closed(twin), color="0.55", lw=1.0, ls=":")
            ax.plot(*_closed(start), color="k", lw=1.0)
            ax.plot(*_closed(goal), color="red", lw=1.3, ls="--")
            ax.plot(*_closed(final), color="tab:green", lw=1.3)
            pts = np.vstack(shown)
            lo, hi = pts.min(axis=0) - 10, pts.max(axis=0) + 10
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(hi[1], lo[1])  # image v points down
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            dist = ep.get("final_contour_distance")
            dist_text = "" if dist is None else f", {dist:.1f} px"
            ax.set_title(f"{policy_label(policy, policy in oracles)}: {_status(ep)}{dist_text}", fontsize=7)
            if j == 0:
                ax.set_ylabel(f"{obj}\nseed {ep['seed']}", fontsize=8)
    legend = "start (black), target (red dashed), final (green)" + (", mirrored target (grey dotted)" if mirror else "")
    fig.suptitle(f"{title}: {legend}" if title else legend, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


#: The held figure's log axis shows final contour distances below this (px) at this value.
DISTANCE_FLOOR_PX = 0.1


def plot_held_and_distance(
    rows: list[dict[str, Any]], objects: list[str], policies: list[str], path: Path, title: str = ""
) -> None:
    """Per object and policy: held rate (grouped bars, top) and final contour distance (box + points, bottom).

    ``rows``: one condition's rows; ``objects`` their object names in order (``row["object"]`` or the
    name inside ``row["env_id"]``). Oracles are hatched and marked †.
    """
    def name(row: dict[str, Any]) -> str:
        return str(row.get("object") or row["env_id"].split("/")[-1].rsplit("-v", 1)[0])

    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(name(row), row["policy"])].append(row)
    oracles = {p for (_, p), g in groups.items() if any(is_oracle_row(r) for r in g)}
    policies = order_policies([p for p in policies if any((o, p) in groups for o in objects)], oracles)
    width = 0.8 / max(1, len(policies))
    fig, (ax0, ax1) = subplots(2, 1, figsize=(max(8.0, 1.6 * len(objects) * max(1, len(policies)) / 4), 7.0),
                                   sharex=True)
    x = np.arange(len(objects))
    for j, policy in enumerate(policies):
        offset = (j - (len(policies) - 1) / 2) * width
        rates, dists = [], []
        for obj in objects:
            g = groups.get((obj, policy), [])
            rates.append(column_stats([r.get("held") for r in g]).mean if g else np.nan)
            dists.append(np.maximum(finite_values([r.get("final_contour_distance") for r in g]), DISTANCE_FLOOR_PX))
        color = POLICY_COLORS.get(policy)
        label = policy_label(policy, policy in oracles)
        ax0.bar(x + offset, rates, width, color=color, label=label, hatch="//" if policy in oracles else None,
                edgecolor="k" if policy in oracles else None, lw=0.5)
        keep = [i for i, d in enumerate(dists) if len(d)]
        if keep:
            box = ax1.boxplot([dists[i] for i in keep], positions=x[keep] + offset, widths=width * 0.8,
                              showfliers=False, patch_artist=True, manage_ticks=False)
            for patch in box["boxes"]:
                patch.set_facecolor(color or "white")
                patch.set_alpha(0.35)
            for i in keep:
                jitter = (np.linspace(-0.3, 0.3, len(dists[i])) if len(dists[i]) > 1 else np.zeros(1)) * width
                ax1.scatter(x[i] + offset + jitter, dists[i], s=6, color=color, zorder=3)
    ax0.set_ylim(0, 1.05)
    ax0.set_ylabel("held rate")
    ax0.legend(ncol=min(6, len(policies)), fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 1.18))
    ax1.set_yscale("log")
    ax1.set_ylabel(f"final contour distance (px, floored at {DISTANCE_FLOOR_PX:g})")
    ax1.set_xticks(x)
    ax1.set_xticklabels(objects, rotation=15, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10, y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_feature_profiles(features: np.ndarray, embedding: np.ndarray, method: str, path: Path) -> None:
    """Fig. 41/44: the 10 features over a motion, and a 2-D embedding coloured by time."""
    fig, (ax0, ax1) = subplots(1, 2, figsize=(11, 4))
    k = np.arange(len(features))
    for i in range(features.shape[1]):
        ax0.plot(k, features[:, i], label=f"s{i + 1}", lw=1.0)
    ax0.set_xlabel("sample (shape index)")
    ax0.set_ylabel("feature value")
    ax0.set_title("contour-moment features along a motion")
    ax0.legend(ncol=5, fontsize=7)
    sc = ax1.scatter(embedding[:, 0], embedding[:, 1], c=k, cmap="coolwarm", s=18)
    ax1.plot(embedding[:, 0], embedding[:, 1], color="0.7", lw=0.5, zorder=0)
    fig.colorbar(sc, ax=ax1, label="sample (blue: first, red: last)")
    ax1.set_title(f"{method} of {len(features)} shapes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
