"""Headless matplotlib figures of the studies (PNG, kept small)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLORS = {"isotropic": "tab:red", "cylindrical": "tab:blue"}
_DPI = 110


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def noise_figures(rows: list[dict], directory: Path) -> list[Path]:
    """``noise_quality.png`` and ``noise_delay.png``: metric against sigma, a panel per alpha/beta pair."""
    plt = _pyplot()
    pairs = sorted({(r["alpha"], r["beta"]) for r in rows}, key=lambda p: (p[0] / p[1], p))
    pairs.sort(key=lambda p: {(1.0, 1.0): 0, (2.0, 1.0): 1, (1.0, 2.0): 2}.get(p, 3))
    kinds = [k for k in ("isotropic", "cylindrical") if any(r["noise"] == k for r in rows)]
    out = []
    for metric, label in (("quality", "insertion quality: distance from centre [m]"),
                          ("delay", "insertion delay [iterations]")):
        fig, axes = plt.subplots(1, len(pairs), figsize=(4.0 * len(pairs), 3.4), sharey=True, squeeze=False)
        for ax, (alpha, beta) in zip(axes[0], pairs):
            for kind in kinds:
                sel = sorted((r for r in rows if r["noise"] == kind and (r["alpha"], r["beta"]) == (alpha, beta)
                              and r[f"{metric}_mean"] is not None), key=lambda r: r["sigma"])
                if not sel:
                    continue
                x = np.array([r["sigma"] for r in sel])
                m = np.array([r[f"{metric}_mean"] for r in sel])
                s = np.array([r[f"{metric}_std"] for r in sel])
                ax.plot(x, m, "o-", color=_COLORS[kind], label=kind, ms=4)
                ax.fill_between(x, m - s, m + s, color=_COLORS[kind], alpha=0.18, lw=0)
            ax.set_title(f"alpha = {alpha:g}, beta = {beta:g}")
            ax.set_xlabel("noise std sigma [m]")
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel(label)
        if axes[0, 0].get_legend_handles_labels()[0]:
            axes[0, 0].legend(loc="best", fontsize=8, title="mean +- std", title_fontsize=8)
        fig.tight_layout()
        path = directory / f"noise_{metric}.png"
        fig.savefig(path, dpi=_DPI)
        plt.close(fig)
        out.append(path)
    return out


def _closed(vertices: np.ndarray) -> np.ndarray:
    return np.vstack([vertices, vertices[:1]])


def stopping_figure(results, path: Path) -> Path:
    """The paper's Fig. 2: field lines coloured by |B|, stopping paths in black, one 3-D panel per loop."""
    plt = _pyplot()
    from matplotlib.colors import LogNorm
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    fig = plt.figure(figsize=(4.2 * len(results), 4.4))
    segments_all = [r.lines.segments() for r in results]
    mags = np.concatenate([m.mean(axis=1) for _, m in segments_all if len(m)])
    norm = LogNorm(vmin=np.percentile(mags, 2), vmax=np.percentile(mags, 98))
    mappable = None
    for i, (result, (segments, magnitude)) in enumerate(zip(results, segments_all)):
        ax = fig.add_subplot(1, len(results), i + 1, projection="3d")
        lines = Line3DCollection(segments, cmap="viridis", norm=norm, linewidths=0.6, alpha=0.75)
        lines.set_array(magnitude.mean(axis=1))
        ax.add_collection(lines)
        mappable = lines
        v = _closed(result.loop.vertices)
        ax.plot(v[:, 0], v[:, 1], v[:, 2], color="tab:orange", lw=2.5)
        for insertion in result.insertions:
            p = insertion.path
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color="black", lw=1.2)
            ax.scatter(*p[-1], color="black", s=10)
        ax.set_xlim(-1.6, 1.6)
        ax.set_ylim(-1.6, 1.6)
        ax.set_zlim(-1.6, 1.6)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=18, azim=-60)
        ax.set_title(f"{result.shape} loop", fontsize=10)
        ax.tick_params(labelsize=6)
    if mappable is not None:
        bar = fig.colorbar(mappable, ax=fig.axes, shrink=0.6, pad=0.02)
        bar.set_label("|B| [T] (I = 1 A)")
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return path


_FAMILY = ("red", "green", "blue", "cyan", "gold")


def alphabeta_figure(result, path: Path) -> Path:
    """The paper's Fig. 3: paths for alpha >= beta (left) and alpha <= beta (right), seen side-on (x-z)."""
    plt = _pyplot()
    ratios = result.ratios
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 4.0), sharey=True)
    groups = ([i for i in np.argsort(ratios) if ratios[i] >= 1.0],
              [i for i in np.argsort(-ratios) if ratios[i] <= 1.0])
    for ax, group, title in zip(axes, groups, ("alpha >= beta", "alpha <= beta")):
        ax.plot([-1, 1], [0, 0], color="tab:orange", lw=4, solid_capstyle="round", label="loop (side-on)")
        for color, i in zip(_FAMILY * 3, group):
            p = result.paths.path(int(i))
            ratio = ratios[i]
            label = f"alpha = {ratio:.3g} beta" if ratio >= 1 else f"alpha = 1/{1 / ratio:.3g} beta"
            ax.plot(p[:, 0], p[:, 2], color=color, lw=1.6, label=label)
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("z [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path
