"""`uav-formation report`: paper-style figures and a markdown report from recorded bags.

Figures (PNG, FIG_DPI), each comparing the given runs where that makes sense:
  formation_<run>.png   3-D and top views at four instants (paper Figs. 17-20)
  formation_error.png   max_i |r_i - r_i^d| over time (paper Figs. 21-22)
  adjacent_distances.png distances between formation-adjacent UAVs (paper Fig. 23)
  extreme_accel.png     required accelerations of the extreme points against the limits
                        (thesis Figs. 5.10-5.14)
  correction.png        the QP correction c_a over time
  reference.png         xi_c against xi_r
  cost.png              J_total accumulated over time (thesis Fig. 5.18)
and report.md with the Table-2 comparison (the paper's numbers alongside) and each run's
health (uav_sim.core.health: healthy, or why not).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uav_sim.analysis.frames import BagFrames, variant_of  # noqa: E402
from uav_sim.analysis.metrics import adjacent_pairs  # noqa: E402
from uav_sim.analysis.tables import comparison_markdown  # noqa: E402

FIG_DPI = 110
WIDE = (11.0, 4.2)
XI_LABELS = {"x": "x (m)", "y": "y (m)", "z": "z (m)", "alpha": "alpha (rad)", "beta": "beta (rad)",
             "gamma": "gamma (rad)"}


def _label(f: BagFrames) -> str:
    return variant_of(f.bag)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=FIG_DPI)
    plt.close(fig)
    return path


def _positions(f: BagFrames, col_prefix: str = "") -> np.ndarray:
    """(K+1, n, 3) positions (true, or desired with col_prefix '_d' suffix)."""
    n = f.scenario.n
    cols = [f"{a}{col_prefix}" for a in ("x", "y", "z")]
    return f.uavs[cols].to_numpy().reshape(-1, n, 3)


def fig_formation(f: BagFrames, out: Path, instants: int = 4) -> Path:
    pos, des = _positions(f), _positions(f, "_d")
    t = f.leader["t"].to_numpy()
    ks = np.linspace(0, len(t) - 1, instants).round().astype(int)
    pairs = adjacent_pairs(f.scenario.formation)
    colours = plt.cm.viridis(np.linspace(0, 0.9, instants))
    fig = plt.figure(figsize=(12.0, 5.0))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    for k, c in zip(ks, colours, strict=True):
        p, d = pos[k], des[k]
        ax3.scatter(p[:, 0], p[:, 1], p[:, 2], color=c, s=25, label=f"t = {t[k]:.1f} s")
        ax3.scatter(d[:, 0], d[:, 1], d[:, 2], facecolors="none", edgecolors=c, s=45)
        ax2.scatter(p[:, 0], p[:, 1], color=c, s=25, label=f"t = {t[k]:.1f} s")
        ax2.scatter(d[:, 0], d[:, 1], facecolors="none", edgecolors=c, s=45)
        for i, j in pairs:
            ax3.plot(*np.stack([p[i], p[j]]).T, color=c, lw=1)
            ax2.plot(*np.stack([p[i, :2], p[j, :2]]).T, color=c, lw=1)
    ax3.plot(pos[:, 0, 0], pos[:, 0, 1], pos[:, 0, 2], color="grey", lw=0.6, ls=":")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title(f"{_label(f)}: formation at four instants (3-D)")
    ax2.set_xlabel("x (m)")
    ax2.set_ylabel("y (m)")
    ax2.set_title("top view (filled: UAVs, open: desired positions)")
    ax2.axis("equal")
    ax2.legend(loc="best", fontsize=8)
    return _save(fig, out / f"formation_{_label(f)}.png")


def fig_formation_error(frames: list[BagFrames], out: Path) -> Path:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=WIDE)
    for f in frames:
        e = f.uavs.pivot(index="t", columns="uav", values="error")
        a1.plot(e.index, e.max(axis=1), label=_label(f))
    first = frames[0]
    e = first.uavs.pivot(index="t", columns="uav", values="error")
    for uav in e.columns:
        a2.plot(e.index, e[uav], lw=1, label=f"UAV {uav}")
    for a in (a1, a2):
        a.set_xlabel("t (s)")
        a.set_ylabel("|r_i - r_i^d| (m)")
        a.grid(alpha=0.3)
    a1.set_title("formation error: max over UAVs")
    a2.set_title(f"per UAV, {_label(first)}")
    a1.legend(fontsize=8)
    a2.legend(fontsize=7, ncol=2)
    return _save(fig, out / "formation_error.png")


def _grid(count: int, width: float = 4.6, height: float = 3.6, cols: int = 3):
    ncols = min(cols, count)
    nrows = -(-count // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(5.5, width * ncols), height * nrows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[count:]:
        ax.set_visible(False)
    return fig, flat[:count]


def fig_adjacent_distances(frames: list[BagFrames], out: Path) -> Path:
    fig, axes = _grid(len(frames))
    for ax, f in zip(axes, frames, strict=True):
        pos = _positions(f)
        t = f.leader["t"].to_numpy()
        form = f.scenario.formation
        for i, j in adjacent_pairs(form):
            ax.plot(t, np.linalg.norm(pos[:, i] - pos[:, j], axis=1), lw=1, label=f"{i + 1}-{j + 1}")
            ax.axhline(np.linalg.norm(form[i] - form[j]), color="grey", ls="--", lw=0.6)
        ax.axhline(f.scenario.scoring.separation_floor, color="red", ls=":", lw=1, label="safety floor")
        ax.set_title(_label(f))
        ax.set_xlabel("t (s)")
        ax.set_ylabel("distance (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    return _save(fig, out / "adjacent_distances.png")


def fig_extreme_accel(frames: list[BagFrames], out: Path) -> Path:
    fig, axes = plt.subplots(3, len(frames), figsize=(max(5.5, 4.2 * len(frames)), 8.0), squeeze=False,
                             sharex=True)
    for col, f in enumerate(frames):
        for row, axis in enumerate(("x", "y", "z")):
            a = f.accel[f.accel["axis"] == axis]
            g = a.groupby("t")
            ax = axes[row][col]
            ax.fill_between(g["t"].first(), g["a_neg"].max(), g["a_pos"].min(), color="green", alpha=0.12,
                            label="within the limits")
            ax.plot(g["t"].first(), g["required"].max(), lw=1, color="C0", label="required, max over points")
            ax.plot(g["t"].first(), g["required"].min(), lw=1, color="C1", label="required, min over points")
            ax.set_ylabel(f"{axis}'' (m/s^2)")
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(_label(f))
        axes[2][col].set_xlabel("t (s)")
    axes[0][0].legend(fontsize=7)
    return _save(fig, out / "extreme_accel.png")


def fig_correction(frames: list[BagFrames], out: Path) -> Path:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=WIDE)
    for f in frames:
        lead = f.leader
        a1.plot(lead["t"], np.linalg.norm(lead[[f"c_a_{n}" for n in ("x", "y", "z")]], axis=1),
                label=_label(f))
        a2.plot(lead["t"], np.linalg.norm(lead[[f"c_a_{n}" for n in ("alpha", "beta", "gamma")]], axis=1),
                label=_label(f))
    a1.set_title("translational correction |c_a[0:3]|")
    a1.set_ylabel("m/s^2")
    a2.set_title("rotational correction |c_a[3:6]|")
    a2.set_ylabel("rad/s^2")
    for a in (a1, a2):
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    return _save(fig, out / "correction.png")


def fig_reference(frames: list[BagFrames], out: Path, comps: tuple[str, ...] = ("x", "z", "alpha")) -> Path:
    fig, axes = plt.subplots(1, len(comps), figsize=(4.0 * len(comps), 3.8))
    for ax, name in zip(axes, comps, strict=True):
        ax.plot(frames[0].leader["t"], frames[0].leader[f"xi_r_{name}"], color="k", ls="--", label="xi_r")
        for f in frames:
            ax.plot(f.leader["t"], f.leader[f"xi_c_{name}"], lw=1, label=f"xi_c, {_label(f)}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(XI_LABELS[name])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("controlled reference xi_c against the desired xi_r")
    return _save(fig, out / "reference.png")


def fig_cost(frames: list[BagFrames], out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    for f in frames:
        u = f.uavs
        l1 = (u[["x", "y", "z"]].to_numpy() - u[["x_d", "y_d", "z_d"]].to_numpy())
        scored = [i for i in range(f.scenario.n) if f"uav_{i + 1}" not in f.gaps]  # as J_total (a fault's gaps)
        per_t = np.abs(l1).sum(axis=1).reshape(-1, f.scenario.n)[:, scored].sum(axis=1)
        t = f.leader["t"].to_numpy()
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (per_t[1:] + per_t[:-1]) * np.diff(t))])
        ax.plot(t, cum, label=f"{_label(f)} (J_total {f.metrics['J_total']:.3g})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("J(t) = sum_i int |r_i^d - r_i|_1 dt (m s)")
    ax.set_title("accumulated formation cost")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out / "cost.png")


def sort_runs(frames: list[BagFrames]) -> list[BagFrames]:
    """Runs in the order of the ablation ladder (then by name)."""
    from uav_sim.config.variants import VARIANTS

    rank = {v: i for i, v in enumerate(VARIANTS)}
    return sorted(frames, key=lambda f: (rank.get(_label(f), len(rank)), str(f.bag)))


def write_report(frames: list[BagFrames], out: Path) -> list[Path]:
    """Every figure and report.md into `out`; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    frames = sort_runs(frames)
    figs = [fig_formation(f, out) for f in frames]
    figs += [fig(frames, out) for fig in (fig_formation_error, fig_adjacent_distances, fig_extreme_accel,
                                          fig_correction, fig_reference, fig_cost)]
    s = frames[0].scenario
    md = [f"# Formation report: {s.name}", "",
          f"{len(frames)} run(s): " + ", ".join(f"`{f.bag}`" for f in frames), "",
          "## Metrics (DESIGN.md section 6) and the paper's Table 2", "",
          comparison_markdown([(_label(f), f.metrics | {"healthy": f.health.healthy}) for f in frames]), "",
          "Paper columns: Huang et al. 2024, Table 2 (MATLAB, loosely defined; compare trends, not digits).", "",
          "## Health", "",
          *[f"- `{_label(f)}`: " + ("healthy" if f.health.healthy else f"**unhealthy**: {f.health.summary}")
            for f in frames], ""]
    captions = {
        "formation_error.png": "Formation error over time (paper Figs. 21-22).",
        "adjacent_distances.png": "Distances between formation-adjacent UAVs; dashed: nominal, dotted: 0.2 m floor "
                                  "(paper Fig. 23).",
        "extreme_accel.png": "Required accelerations of the formation's extreme points against the limits "
                             "(thesis Figs. 5.10-5.14).",
        "correction.png": "The QP correction c_a.",
        "reference.png": "Controlled reference xi_c against the desired reference xi_r.",
        "cost.png": "Accumulated cost J(t) (thesis Fig. 5.18).",
    }
    md += ["## Figures", ""]
    for p in figs:
        caption = captions.get(p.name, f"Formation at four instants, 3-D and top view (paper Figs. 17-20): "
                                       f"{p.stem.removeprefix('formation_')}.")
        md += [f"![{p.stem}]({p.name})", "", caption, ""]
    report = out / "report.md"
    report.write_text("\n".join(md))
    return [*figs, report]
