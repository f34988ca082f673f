"""The benchmark's figures, drawn with matplotlib (a benchmark dependency: locks/bench.lock, never in the extension).

- convergence_figure: one column per scene; relMSE against wall time (top) and RMSE against spp with an spp^-1/2
  guide (bottom), log-log, both engines.
- image_strip: Kajiya | Cycles | Kajiya - Cycles for one scene at equal time, the images on one exposure.
- error_time_figure: each preset's measured relMSE against its render time, one panel per scene.
Images are (H, W, 3) linear radiance, row 0 = top.
"""
import numpy as np

from engine_core.vec import LUMINANCE

COLORS = {"Kajiya": "tab:blue", "Kajiya COMPILED": "tab:blue", "Kajiya NUMPY": "tab:green", "Cycles": "tab:orange"}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")                   # files only: no display, the same PNG on every machine
    import matplotlib.pyplot as plt
    return plt


def _plain_ticks(ax):
    """Log axes labelled 0.5, 1, 2 rather than 5x10^-1 (matplotlib's default on short ranges)."""
    from matplotlib import ticker
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        axis.set_minor_formatter(ticker.NullFormatter())


def _save(fig, path):
    fig.savefig(path, dpi=100)
    _pyplot().close(fig)


def convergence_figure(path, points, refs, engines=("Kajiya", "Cycles")):
    """``points``: convergence.Point records; ``refs``: {scene: {"size": ...}}. Writes a PNG to ``path``."""
    plt = _pyplot()
    scenes = list(dict.fromkeys(p.scene for p in points))
    fig, axes = plt.subplots(2, len(scenes), figsize=(5.2 * len(scenes), 7.8), squeeze=False)
    for col, scene in enumerate(scenes):
        top, bottom = axes[0, col], axes[1, col]
        for engine in engines:
            for series, style, label in (("time", "o-", "time limit"), ("spp", "s--", "spp ladder")):
                pts = sorted((p for p in points if p.scene == scene and p.engine == engine and p.series == series),
                             key=lambda p: p.spp if series == "spp" else p.budget_s)
                pts = [p for p in pts if p.rel_mse > 0]
                if pts:
                    top.loglog([p.wall_s for p in pts], [p.rel_mse for p in pts], style, color=COLORS[engine],
                               label=f"{engine} ({label})")
            ladder = [p for p in points if p.scene == scene and p.engine == engine and p.series == "spp"
                      and p.rmse > 0]
            if ladder:
                ladder.sort(key=lambda p: p.spp)
                bottom.loglog([p.spp for p in ladder], [p.rmse for p in ladder], "o-" if engine.startswith("Kajiya") else "s-",
                              color=COLORS[engine], label=engine)
        ladder = [p for p in points if p.scene == scene and p.series == "spp" and p.rmse > 0]
        if ladder:
            first = min(ladder, key=lambda p: (p.spp, p.engine))
            n = np.array([1.0, max(p.spp for p in ladder)])
            bottom.loglog(n, first.rmse * (n / first.spp) ** -0.5, ":", color="grey", label="spp^-1/2")
        top.set(title=f"{scene} {refs[scene]['size']}", xlabel="wall time per render (s)",
                ylabel="relMSE (reference noise removed)")
        bottom.set(title=f"{scene}: RMSE vs spp", xlabel="samples per pixel", ylabel="RMSE (reference noise removed)")
        for ax in (top, bottom):
            _plain_ticks(ax)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def _display(rgb, white):
    """Linear radiance / ``white``, clipped to [0, 1], sRGB-encoded (IEC 61966-2-1)."""
    x = np.clip(np.nan_to_num(rgb) / white, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def image_strip(path, kajiya, cycles, title):
    """Kajiya | Cycles | the luminance of Kajiya - Cycles (diverging, symmetric about 0, its colour bar in
    radiance units). Both images share one exposure: the Cycles image's 99.5th luminance percentile is white."""
    plt = _pyplot()
    white = max(float(np.percentile(cycles @ LUMINANCE, 99.5)), 1e-9)
    diff = (kajiya - cycles) @ LUMINANCE
    limit = max(float(np.percentile(np.abs(diff), 99.5)), 1e-9)
    h, w = kajiya.shape[:2]
    fig, axes = plt.subplots(1, 3, figsize=(3 * 3.4, 3.4 * h / w + 0.7))
    for ax, image, label in ((axes[0], kajiya, "Kajiya"), (axes[1], cycles, "Cycles")):
        ax.imshow(_display(image, white), interpolation="nearest")
        ax.set_title(label)
    shown = axes[2].imshow(diff, cmap="RdBu_r", vmin=-limit, vmax=limit, interpolation="nearest")
    axes[2].set_title("Kajiya - Cycles (luminance)")
    fig.colorbar(shown, ax=axes[2], fraction=0.046, pad=0.04)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def error_time_figure(path, rows, title):
    """``rows``: dicts with scene, preset, seconds, rel_mse (one per preset and scene). One panel per scene,
    relMSE against render seconds (log-log), each point labelled with its preset."""
    plt = _pyplot()
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, len(scenes), figsize=(5.2 * len(scenes), 4.2), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        pts = sorted((r for r in rows if r["scene"] == scene and r["rel_mse"] > 0), key=lambda r: r["seconds"])
        ax.loglog([r["seconds"] for r in pts], [r["rel_mse"] for r in pts], "o-", color=COLORS["Kajiya"])
        for r in pts:
            ax.annotate(r["preset"], (r["seconds"], r["rel_mse"]), textcoords="offset points", xytext=(5, 5),
                        fontsize=8)
        ax.set(title=f"{scene}: {title}", xlabel="render time (s)", ylabel="relMSE (reference noise removed)")
        _plain_ticks(ax)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
