"""Tables and figures of an evaluation: CSV, per-object Markdown tables (paper Fig. 13/17) and PNGs.

Figures: ``||e1||`` and velocity curves (Fig. 5/15), contour trajectories (Fig. 6/10: initial black,
intermediate green, target red) and feature profiles with a 2-D embedding of 100 shapes (Fig. 41/44).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: Columns of the per-object table: (CSV key, header, format).
TABLE_COLUMNS = (
    ("success", "success", "{:.0%}"),
    ("T_max", "T_max (steps)", "{:.0f}"),
    ("t_d", "t_d (s)", "{:.2f}"),
    ("t_s", "t_s (s)", "{:.2f}"),
    ("IAE", "IAE", "{:.3f}"),
    ("final_error", "final ‖e1‖", "{:.4f}"),
    ("final_contour_distance", "contour dist. (px)", "{:.2f}"),
    ("jacobian_error", "Jacobian rel. error", "{:.2f}"),
)
POLICY_COLORS = {
    "RLS": "tab:blue", "LKF": "tab:orange", "LSMC": "tab:green", "FTSMC": "tab:red",
    "PPO": "tab:purple", "SAC": "tab:brown", "TD3": "tab:pink", "SAC+HER": "tab:olive",
}


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """All per-episode metrics, one row per (object, policy, seed)."""
    keys = sorted({k for row in rows for k in row})
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def _finite(values: list[Any]) -> np.ndarray:
    arr = np.array([np.nan if v is None else float(v) for v in values], dtype=float)
    return arr[np.isfinite(arr)]


def aggregate(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, tuple[float, float, int]]]:
    """(env_id, policy) -> column -> (mean, std, count of finite values) over seeds."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["env_id"], row["policy"])].append(row)
    out = {}
    for key, group in groups.items():
        stats = {}
        for col, _, _ in TABLE_COLUMNS:
            vals = _finite([r.get(col) for r in group])
            stats[col] = (
                (float(vals.mean()), float(vals.std()), len(vals)) if len(vals) else (math.nan, 0.0, 0)
            )
        stats["n"] = (len(group), 0.0, len(group))
        out[key] = stats
    return out


def markdown_table(env_id: str, stats: dict, policies: list[str]) -> str:
    """The per-object table: mean +- std over seeds (t_d, t_s over the episodes where they exist)."""
    header = "| policy | " + " | ".join(h for _, h, _ in TABLE_COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(TABLE_COLUMNS) + 1)]
    for policy in policies:
        if (env_id, policy) not in stats:
            continue
        s = stats[(env_id, policy)]
        cells = []
        for col, _, fmt in TABLE_COLUMNS:
            mean, std, count = s[col]
            if count == 0:
                cells.append("—")
            elif col == "success":
                cells.append(fmt.format(mean))
            else:
                extra = "" if count == s["n"][0] else f" ({count}/{s['n'][0]})"
                cells.append(f"{fmt.format(mean)} ± {fmt.format(std)}{extra}")
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_error_curves(env_id: str, episodes: dict[str, dict], path: Path) -> None:
    """Fig. 5/15: ||e1|| of each controller (top) and its velocity commands (bottom)."""
    policies = list(episodes)
    fig, axes = plt.subplots(
        2, max(1, len(policies)), figsize=(3.6 * max(1, len(policies)), 6.0), squeeze=False
    )
    gs = axes[0, 0].get_gridspec()
    for ax in axes[0, :]:
        ax.remove()
    top = fig.add_subplot(gs[0, :])
    for policy, ep in episodes.items():
        t = np.arange(len(ep["errors"])) * ep["dt"]
        top.semilogy(t, np.maximum(ep["errors"], 1e-4), label=policy, color=POLICY_COLORS.get(policy))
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
        ax.set_title(f"{policy}: velocity u")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("m/s, rad/s")
    axes[1, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_contour_trajectories(
    env_id: str, episodes: dict[str, dict], path: Path, image_size=(640, 480)
) -> None:
    """Fig. 6/10: contours over an episode, initial black, intermediate green, target red."""
    policies = list(episodes)
    fig, axes = plt.subplots(1, len(policies), figsize=(3.8 * len(policies), 3.4), squeeze=False)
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
        status = "success" if ep["success"] else (ep["failure"] or "not converged")
        ax.set_title(f"{policy} ({status}, {ep['steps']} steps)", fontsize=9)
        ax.set_xlabel("u (px)")
    axes[0, 0].set_ylabel("v (px)")
    fig.suptitle(f"{env_id}: initial (black), intermediate (green), target (red dashed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_feature_profiles(features: np.ndarray, embedding: np.ndarray, method: str, path: Path) -> None:
    """Fig. 41/44: the 10 features over a motion, and a 2-D embedding coloured by time."""
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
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
    plt.close(fig)
