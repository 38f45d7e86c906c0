"""A study's figures: each default metric against each swept parameter, one line per variant.

figures/<parameter>.png holds one panel per metric of FIGURE_METRICS. At every value of the
parameter the line is the median of the runs there (the max for accel_violation_s: one run over
the limits is what matters) over everything else that varies (seeds, drawn scenarios, the other
parameters), and the band their min-max. A sampled parameter has a value a run: its runs are
put into BINS bins of equal count, each drawn at its median value with the bin's interquartile
band, over the runs themselves as dots. Runs with an error, and non-finite values, are left out.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

FIGURE_METRICS = (("J_total", "median"), ("final_task_error_m", "median"), ("min_separation_m", "median"),
                  ("accel_violation_s", "max"))
FIG_DPI = 110
MAX_LEVELS = 12  # more distinct values than this: binned
BINS = 8


def _levels(x: pd.Series) -> tuple[list, bool]:
    """The parameter's values in order of first appearance; numeric (plot at their values) or not."""
    values = list(dict.fromkeys(v for v in x if v is not None and not (isinstance(v, float) and np.isnan(v))))
    numeric = all(isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_)) for v in values)
    return (sorted(values) if numeric else values), numeric


def _stat(y: np.ndarray, how: str) -> float:
    return float(np.max(y) if how == "max" else np.median(y))


def _curve(xs: np.ndarray, ys: np.ndarray, levels: list, binned: bool, numeric: bool,
           how: str) -> tuple[np.ndarray, ...]:
    """(x, line, band low, band high) of one variant's runs of one metric."""
    pts = []
    if binned:
        order = np.argsort(xs, kind="stable")
        for chunk in np.array_split(order, min(BINS, len(order))):
            if len(chunk):
                y = ys[chunk]
                pts.append((float(np.median(xs[chunk])), _stat(y, how), *np.percentile(y, [25, 75])))
    else:
        for i, level in enumerate(levels):
            y = ys[xs == i]
            if len(y):
                pts.append((float(level) if numeric else i, _stat(y, how), y.min(), y.max()))
    return tuple(np.array(c, dtype=float) for c in zip(*pts, strict=True)) if pts else (np.array([]),) * 4


def _panel(ax, data: pd.DataFrame, key: str, metric: str, how: str, variants: Sequence[str], log_x: bool) -> None:
    levels, numeric = _levels(data[key])
    binned = numeric and len(levels) > MAX_LEVELS
    for variant in variants:
        rows = data[(data["variant"] == variant)]
        y = pd.to_numeric(rows[metric].astype("object"), errors="coerce").to_numpy(dtype=float)
        if binned:
            x = rows[key].to_numpy(dtype=float)
        else:
            index = {repr(v): i for i, v in enumerate(levels)}
            x = np.array([index.get(repr(v), -1) for v in rows[key]], dtype=float)
        ok = np.isfinite(y) & np.isfinite(x) & (binned | (x >= 0))
        cx, line, lo, hi = _curve(x[ok], y[ok], levels, binned, numeric, how)
        if not len(cx):
            continue
        if binned:
            ax.scatter(x[ok], y[ok], s=6, alpha=0.3)
        (drawn,) = ax.plot(cx, line, marker="o", ms=3, label=variant)
        ax.fill_between(cx, lo, hi, alpha=0.2, color=drawn.get_color())
    if not numeric:
        ax.set_xticks(range(len(levels)), [str(v) for v in levels], rotation=30, ha="right", fontsize=7)
    elif log_x and all(v > 0 for v in levels):
        ax.set_xscale("log")
        ax.minorticks_off()  # a third of the figure's drawing time, for ticks nobody reads
    band = "interquartile band of each bin" if binned else "min-max band"
    ax.set_title(f"{metric}: {how}, {band}", fontsize=9)
    ax.set_xlabel(key)
    ax.grid(alpha=0.3)


def figure_name(key: str) -> str:
    """The PNG of one parameter (its key, with anything but letters, digits, '.', '_' and '-' as '_')."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", key) + ".png"


def _figure(key: str, data: pd.DataFrame, variants: Sequence[str], folder: Path, log_keys: Sequence[str]) -> Path:
    """The PNG of one parameter."""
    levels, numeric = _levels(data[key])
    wide = numeric and len(levels) > 1 and min(levels) > 0 and max(levels) >= 10 * min(levels)
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.0))
    for ax, (metric, how) in zip(axes.flat, FIGURE_METRICS, strict=True):
        _panel(ax, data, key, metric, how, variants, key in log_keys or wide)
    if axes.flat[0].get_legend_handles_labels()[0]:
        axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{len(data)} runs against {key}", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.91, bottom=0.08 if numeric else 0.16, hspace=0.4,
                        wspace=0.2)  # fixed margins: the figure is drawn once, by savefig (tight_layout: twice)
    path = folder / "figures" / figure_name(key)
    fig.savefig(path, dpi=FIG_DPI)
    plt.close(fig)
    return path


def write_figures(table: pd.DataFrame, params: Sequence[str], folder: Path, log_keys: Sequence[str] = (),
                  workers: int = 1) -> list[Path]:
    """One PNG per swept parameter under folder/figures, on `workers` local processes; the files written."""
    from uav_sim.study.executor import Rollouts

    data = table[table["status"].isin(["ok", "unhealthy"])]
    if data.empty or not params:
        return []
    (folder / "figures").mkdir(parents=True, exist_ok=True)
    draw = functools.partial(_figure, data=data, variants=list(dict.fromkeys(table["variant"])), folder=folder,
                             log_keys=tuple(log_keys))
    with Rollouts(draw, max(1, min(workers, len(params)))) as pool:
        return pool.map(list(params))
