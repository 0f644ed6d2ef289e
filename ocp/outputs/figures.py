"""Figures named after the report's (Figs. 9-12) and the OCP comparison, as PNG."""

from __future__ import annotations

import io
import threading
import zlib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ocp.base.scenario import Scenario
from ocp.task.planner import Trajectory

if TYPE_CHECKING:
    import matplotlib.pyplot as plt

STYLE = {"pointwise": ("C0", "-"), "intuitive": ("C3", "--"), "ocp": ("C2", "-"),
         "lower bound": ("k", ":")}
DPI = 110


def pyplot() -> ModuleType:
    """matplotlib.pyplot on the Agg backend, imported on the first figure: not at start-up of a
    command that draws none (about 0.5 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot

    return matplotlib.pyplot


#: The figures drawn in this thread, by layout, each with its axes, kept for the next figure of
#: the same layout (matplotlib is not thread-safe, so a thread reuses its own alone): making the
#: axes and their ticks was two fifths of a torque figure's time. A reused figure gives the
#: pixels of a new one (tests/outputs/test_figures.py).
_KEPT = threading.local()


def layout(key: tuple, make: Callable[[], tuple[plt.Figure, Any]]) -> tuple[plt.Figure, Any]:
    """make()'s (figure, axes), or those of the last figure of layout ``key`` in this thread,
    emptied: every artist, legend, title and label removed, autoscaling on again."""
    kept = getattr(_KEPT, "figures", None)
    if kept is None:
        kept = _KEPT.figures = {}
    if key not in kept:
        kept[key] = make()
        return kept[key]
    fig, axes = kept[key]
    for ax in fig.axes:
        for artist in (*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images):
            artist.remove()
        ax.containers.clear()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_title("")
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.relim()
        ax.set_autoscale_on(True)
    if fig.get_suptitle():
        fig.suptitle("")
    return fig, axes


def drop_kept() -> None:
    """Forget this thread's kept figures (layout): the next of each layout is made new."""
    for fig, _ in getattr(_KEPT, "figures", {}).values():
        pyplot().close(fig)
    _KEPT.figures = {}


def case_label(scenario: Scenario) -> str:
    """'no load' or 'payload 3 kg': the load case in titles and summaries."""
    m = scenario.robot.payload_mass
    return "no load" if m == 0 else f"payload {m:g} kg"


def shade_contact(ax: plt.Axes, traj: Trajectory) -> None:
    """Grey bands where the probe is pressed on the head (one artist for all of them)."""
    spans = [(on, off - on) for on, off, _ in traj.dwells]
    if spans:
        ax.broken_barh(spans, (0, 1), transform=ax.get_xaxis_transform(), color="0.88", lw=0,
                       zorder=0, label="contact")


def _torque_axes(title: str, rows: int = 4) -> tuple[plt.Figure, np.ndarray]:
    fig, axes = layout(("torques", rows), lambda: pyplot().subplots(
        rows, 1, figsize=(11, 2.1 * rows + 0.6), sharex=True))
    fig.suptitle(title)
    return fig, axes


def _label_torques(axes: np.ndarray) -> None:
    for ax, name in zip(axes[:3], ("tau3", "tau4", "tau5"), strict=True):
        ax.set_ylabel(f"{name} [N m]")
    axes[3].set_ylabel("tau3²+tau4²+tau5²\n[N² m²]")
    axes[-1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=4, fontsize=8)


#: Figure margins [in] (left, right, bottom, top): room for two-line axis labels, five-digit
#: ticks, and above the axes TITLE_LINE_IN per line of the titles. Fixed rather than
#: tight_layout's, which took a third of a figure's time.
MARGINS_IN = (0.95, 0.2, 0.55, 0.2)
TITLE_LINE_IN = 0.24
#: [in] more at the bottom for a legend placed below the axes.
LEGEND_BELOW_IN = 0.45
#: PNG encoding (write_png): zlib level 1 with its run-length strategy on RGB, the plots'
#: long runs of one colour. On ocp_torques.png (1210 x 990) Pillow took 30 ms and 149 kB so,
#: against 65 ms and 185 kB for savefig's RGBA at level 1 and 56 ms and 157 kB at level 6.
PNG_COMPRESSION = 1
PNG_STRATEGY = zlib.Z_RLE


def _title_lines(fig: plt.Figure) -> int:
    """Lines of text above the top axes: the figure's suptitle and the tallest axes title."""
    def lines(text: str) -> int:
        return text.count("\n") + 1 if text else 0

    return lines(fig.get_suptitle()) + max((lines(ax.get_title()) for ax in fig.axes),
                                           default=0)


def fixed_layout(fig: plt.Figure, legend_below: bool = False, columns: int = 1) -> None:
    """The axes placed within MARGINS_IN (and the titles' lines), ``columns`` side by side
    with the left margin between them, for each its own y label and ticks."""
    w, h = fig.get_size_inches()
    left, right, bottom, top = MARGINS_IN
    top += TITLE_LINE_IN * _title_lines(fig)
    bottom += LEGEND_BELOW_IN if legend_below else 0.0
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=0.12)
    if columns > 1:
        width = (w - left - right - (columns - 1) * left) / columns
        fig.subplots_adjust(wspace=left / width)


def _save(fig: plt.Figure, path: Path, legend_below: bool = False) -> Path:
    """fig into the PNG file path, kept (layout) for the next figure of its layout."""
    fixed_layout(fig, legend_below)
    write_png(fig, path, DPI)
    return path


def _single(size: tuple[float, float] = (11, 4.2)) -> tuple[plt.Figure, plt.Axes]:
    """A figure of one axes of ``size`` [in] (layout)."""
    return layout(("single", size), lambda: pyplot().subplots(figsize=size))


def write_png(fig: plt.Figure, path: Path | str, dpi: float) -> None:
    """fig rendered at dpi into the PNG file path: the pixels of fig.savefig(path, dpi=dpi),
    written as RGB where every pixel is opaque (else RGBA), with matplotlib's metadata."""
    import matplotlib
    from PIL import Image, PngImagePlugin

    buf = io.BytesIO()
    fig.savefig(buf, format="rgba", dpi=dpi)
    raw = buf.getbuffer()
    # Agg's canvas: the figure's size in pixels, truncated (RendererAgg)
    size = (int(fig.get_figwidth() * dpi), int(fig.get_figheight() * dpi))
    if raw.nbytes != 4 * size[0] * size[1]:
        raise RuntimeError(f"matplotlib rendered {raw.nbytes} bytes, not {size[0]} x {size[1]} "
                           f"RGBA pixels")
    img = Image.frombuffer("RGBA", size, raw, "raw", "RGBA", 0, 1)
    if img.getextrema()[3] == (255, 255):
        img = img.convert("RGB")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                              "https://matplotlib.org/")
    img.save(path, format="png", dpi=(dpi, dpi), pnginfo=info,
             compress_level=PNG_COMPRESSION, compress_type=PNG_STRATEGY)


def fig09_perturbation(traj: Trajectory, criterion: np.ndarray, perturbed: np.ndarray,
                       case: str, beaten: int, path: Path, stride: int = 10) -> Path:
    """Criterion of the optimum and of the perturbed d2 (eq. 28) over time."""
    fig, ax = _single()
    shade_contact(ax, traj)
    k = np.arange(0, traj.samples, stride)
    tt = np.repeat(traj.t[k], perturbed.shape[1])
    ax.scatter(tt, perturbed[k].ravel(), s=1.5, color="C3", alpha=0.25, rasterized=True,
               label=f"perturbed d2* + 0.1 (rand - 0.5), {perturbed.shape[1]} per sample"
                     f" (every {stride}th sample shown)")
    ax.plot(traj.t, criterion, color="C0", lw=1.4, label="pointwise optimum d2*")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tau3²+tau4²+tau5² [N² m²]")
    ax.set_title(f"Fig. 9 — random perturbation of the optimum ({case}): "
                 f"{beaten} samples where a perturbation is better")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path, legend_below=True)


def fig_torques(traj: Trajectory, curves: dict[str, np.ndarray], title: str, path: Path,
                styles: dict[str, tuple[str, str]] | None = None) -> Path:
    """tau3..tau5 and the criterion of several methods (each curve (3, N) torques)."""
    fig, axes = _torque_axes(title)
    for ax in axes:
        shade_contact(ax, traj)
    for name, tau in curves.items():
        color, ls = (styles or STYLE).get(name, ("C4", "-"))
        for r in range(3):
            axes[r].plot(traj.t, tau[r], color=color, ls=ls, lw=1.1, label=name)
        axes[3].plot(traj.t, np.sum(tau**2, axis=0), color=color, ls=ls, lw=1.1, label=name)
    _label_torques(axes)
    return _save(fig, path)


def fig_d2(traj: Trajectory, sols: dict[str, np.ndarray], scenario: Scenario, title: str,
           path: Path) -> Path:
    """d2(t) of several methods with the stroke drawn, and d2's speed against its limit."""
    fig, (ax, av) = layout(("d2",), lambda: pyplot().subplots(
        2, 1, figsize=(11, 6.2), sharex=True, gridspec_kw={"height_ratios": [2, 1]}))
    for a in (ax, av):
        shade_contact(a, traj)
    lo, hi = scenario.limits.d2
    for y in (lo, hi):
        ax.axhline(y, color="k", lw=0.8, ls="-.")
    ax.text(traj.t[-1], hi, "stroke limit ", va="bottom", ha="right", fontsize=8)
    vlim = scenario.limits.d2_speed
    for y in (-vlim, vlim):
        av.axhline(y, color="k", lw=0.8, ls="-.")
    for name, d2 in sols.items():
        color, ls = STYLE.get(name, ("C4", "-"))
        ax.plot(traj.t, d2, color=color, ls=ls, lw=1.3, label=name)
        av.plot(traj.t[:-1], np.diff(d2) / traj.dt, color=color, ls=ls, lw=1.0, label=name)
    ax.set_ylabel("d2 [m]")
    av.set_ylabel("d2 speed [m/s]")
    av.set_ylim(-4 * vlim, 4 * vlim)
    av.set_xlabel("time t [s]")
    av.text(traj.t[-1], vlim, "speed limit (view clipped at 4x) ", va="bottom", ha="right",
            fontsize=8)
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    for a in (ax, av):
        a.grid(alpha=0.3)
    return _save(fig, path)


def fig12_static_vs_dynamic(traj: Trajectory, static: np.ndarray, dynamic: np.ndarray,
                            case: str, summary: dict, path: Path) -> Path:
    """Static against full inverse-dynamics torques along the solution (report Fig. 12)."""
    title = (f"Fig. 12 — static vs full inverse dynamics along the pointwise optimum ({case}, "
             f"v_max = {summary['v_max']} m/s, a_max = {summary['a_max']} m/s²)\nlargest "
             f"difference {summary['largest_difference_Nm']:.3f} N m (at the d2 jumps of the "
             f"contact switches), {summary['largest_difference_away_from_switches_Nm']:.3f} N m "
             f"more than {summary['away_from_switches_window_s']} s away from them")
    styles = {"static": ("C0", "-"), "full dynamics": ("C1", "--")}
    return fig_torques(traj, {"static": static, "full dynamics": dynamic}, title, path, styles)


def fig_criterion(traj: Trajectory, curves: dict[str, np.ndarray], title: str, path: Path
                  ) -> Path:
    """tau3² + tau4² + tau5² over time for several methods."""
    fig, ax = _single()
    shade_contact(ax, traj)
    for name, c in curves.items():
        color, ls = STYLE.get(name, ("C4", "-"))
        ax.plot(traj.t, c, color=color, ls=ls, lw=1.2, label=name)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tau3²+tau4²+tau5² [N² m²]")
    ax.set_title(title)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=5, fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path, legend_below=True)


def fig_clearance(traj: Trajectory, curves: dict[str, np.ndarray], limit: float | None,
                  title: str, path: Path) -> Path:
    """The smallest clearance of joints 3-5 from the head over time, per method, with the limit
    (negative: a joint outside the head)."""
    fig, ax = _single()
    shade_contact(ax, traj)
    for name, c in curves.items():
        color, ls = STYLE.get(name, ("C4", "-"))
        ax.plot(traj.t, c, color=color, ls=ls, lw=1.2, label=f"{name} (least {c.min():.3f} m)")
    ax.axhline(0.0, color="k", lw=1.0, label="head surface")
    if limit is not None:
        ax.axhline(limit, color="C1", lw=1.0, ls="-.", label=f"limits.head_clearance {limit} m")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("least clearance of joints 3-5 [m]")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_peak_torques(peaks: dict[str, np.ndarray], ratings: np.ndarray | None, title: str,
                     path: Path) -> Path:
    """max |tau_i| over the trajectory per joint and method, beside the ratings where given."""
    fig, ax = _single((8, 4.2))
    width = 0.8 / max(len(peaks), 1)
    x = np.arange(3)
    for n, (name, peak) in enumerate(peaks.items()):
        color, _ = STYLE.get(name, ("C4", "-"))
        bars = ax.bar(x + (n - (len(peaks) - 1) / 2) * width, peak, width, color=color,
                      label=name)
        ax.bar_label(bars, fmt="%.2f", fontsize=7)
    if ratings is not None:
        rated = [i for i, r in enumerate(ratings) if np.isfinite(r)]
        for i in rated:  # one legend entry, on the first joint that has a rating
            ax.hlines(ratings[i], i - 0.45, i + 0.45, color="k", ls="-.", lw=1.0,
                      label="rating" if i == rated[0] else None)
    ax.set_xticks(x, ["joint 3", "joint 4", "joint 5"])
    ax.set_ylabel("peak |tau_i| [N m]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)
