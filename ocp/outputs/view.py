"""`headscan view`: 3D pictures and an animation of the inspection, from the OCP solution.

Every point of the machine is computed by the generated model (``frame_origins``,
``frame_axes``, ``probe_axis``) from the solved joint trajectory, and the penetrations by
``ocp.head`` from the scenario alone, so a wrong model shows as a tip that misses its penetration.

- ``view.png``: a grid (2 columns) of instants; by default four dwells spread over the inspection.
- ``inspection.gif`` (``--animate``): the whole inspection, one frame per FRAME_STEP seconds of
  trajectory at FPS frames per second (5x real time).

The drawing is split into pure geometry (``arm_polyline``, ``machine_geometry``, ``head_lines``)
and ``draw_machine``, which returns its matplotlib artists so that a test can read back what was
drawn.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import PillowWriter
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from ocp.base.errors import UserError
from ocp.base.files import Staging, check_destinations, check_out_dir
from ocp.base.progress import Progress
from ocp.base.scenario import Head, Scenario, load
from ocp.model.functions import evaluate
from ocp.model.poses import clearances
from ocp.outputs.figures import case_label, write_png
from ocp.task.head import surface_height
from ocp.task.planner import PlanningError, Trajectory, plan

FPS = 10           # frames per second of the animation
FRAME_STEP = 0.5   # [s] of trajectory per frame: FRAME_STEP * FPS = 5x real time
TABLE_RADIUS = 0.2  # [m] drawn radius of the rotary table (not in the report; for the picture)
PROBE_LENGTH = 0.05  # [m] drawn probe body, ending at the tip O5
AXIS_LENGTH = 0.25   # [m] drawn probe axis beyond the tip (outwards, through the head wall)
MAX_INSTANTS = 12
PNG_DPI = 110
GIF_DPI = 90

COLORS = {
    "head": "0.55", "table": "0.35", "axis": "#1f4e9c", "carriage": "#1f4e9c",
    "column": "#6b4c9a", "links": "#e07b00", "probe": "#c00000", "probe_axis": "#c00000",
    "pending": "0.45", "visited": "#2b8a3e", "current": "#d00000", "path": "#e07b00",
}


# --- geometry (pure) ------------------------------------------------------------------------


def arm_polyline(Q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The drawn machine from the model: carriage foot on the linear axis (O1 + d2 z1), joint 3
    (O2, top of the column), O3, O4 and the probe tip O5. (5, 3) for q (5,), (N, 5, 3) for Q (5, N).
    """
    Q = np.asarray(Q, dtype=float)
    origins = evaluate("frame_origins", Q, p).reshape(3, 6, *Q.shape[1:])
    z = evaluate("frame_axes", Q, p).reshape(3, 6, *Q.shape[1:])
    foot = origins[:, 1] + Q[1] * z[:, 1]
    pts = np.stack([foot, *(origins[:, i] for i in (2, 3, 4, 5))], axis=1)  # (3, 5, ...)
    return pts.T if Q.ndim == 1 else np.transpose(pts, (2, 1, 0))


@dataclass(frozen=True)
class MachineGeometry:
    """Everything drawn for one configuration, in F0 [m]."""

    table: np.ndarray       # (n, 3) outline of the rotary-table disk, centred on O0
    axis: np.ndarray        # (2, 3) the linear axis over the stroke, along z1
    column: np.ndarray      # (2, 3) carriage foot -> O2 (joint 3)
    links: np.ndarray       # (4, 3) O2 -> O3 -> O4 -> O5 (the three IGUS links)
    probe: np.ndarray       # (2, 3) probe body along the probe axis, ending at the tip O5
    probe_axis: np.ndarray  # (2, 3) O5 -> O5 + AXIS_LENGTH x5

    @property
    def tip(self) -> np.ndarray:
        return self.links[-1]


def machine_geometry(q: np.ndarray, p: np.ndarray, stroke: tuple[float, float],
                     bounds: tuple[np.ndarray, np.ndarray] | None = None) -> MachineGeometry:
    """The drawn geometry of configuration q (5,), all from the generated model. With
    ``bounds`` (lo, hi) the probe axis's extension is cut where it leaves the box."""
    q = np.asarray(q, dtype=float)
    origins = evaluate("frame_origins", q, p).reshape(3, 6).T
    z = evaluate("frame_axes", q, p).reshape(3, 6).T
    x5 = evaluate("probe_axis", q, p)
    poly = arm_polyline(q, p)
    # The table's plane is spanned by z1 (the linear axis) and z0 x z1, about z0 at O0.
    u = z[1]
    w = np.cross(z[0], u)
    phi = np.linspace(0, 2 * np.pi, 49)
    table = origins[0] + TABLE_RADIUS * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    return MachineGeometry(
        table=table,
        axis=np.stack([origins[1] + stroke[0] * z[1], origins[1] + stroke[1] * z[1]]),
        column=poly[:2],
        links=poly[1:],
        probe=np.stack([poly[-1] - PROBE_LENGTH * x5, poly[-1]]),
        probe_axis=np.stack([poly[-1], poly[-1] + _ray_length(poly[-1], x5, bounds) * x5]),
    )


def _ray_length(start: np.ndarray, direction: np.ndarray,
                bounds: tuple[np.ndarray, np.ndarray] | None) -> float:
    """AXIS_LENGTH, or less where start + t direction leaves the box."""
    if bounds is None:
        return AXIS_LENGTH
    lo, hi = bounds
    t = [((hi[i] if direction[i] > 0 else lo[i]) - start[i]) / direction[i]
         for i in range(3) if abs(direction[i]) > 1e-12]
    return float(np.clip(min([AXIS_LENGTH, *t]), 0.0, AXIS_LENGTH))


def head_lines(head: Head, meridians: int = 48, parallels: int = 10, n: int = 60
               ) -> list[np.ndarray]:
    """Wireframe of the cap z = d + b sqrt(1 - r^2/a^2): meridians and parallels, each (n, 3)."""
    lines = []
    rings = np.linspace(0.0, np.pi / 2, parallels + 1)[:-1]
    # r = a cos(s): even spacing along the meridian; meridians end on the top ring
    s = np.linspace(0.0, rings[-1], n)
    for k in range(meridians):
        phi = 2 * np.pi * k / meridians
        r = head.a * np.cos(s)
        lines.append(np.column_stack([r * np.cos(phi), r * np.sin(phi),
                                      surface_height(head, r)]))
    phi = np.linspace(0.0, 2 * np.pi, 4 * n)
    for s_k in rings:
        r = head.a * np.cos(s_k)
        lines.append(np.column_stack([r * np.cos(phi), r * np.sin(phi),
                                      np.full_like(phi, surface_height(head, r))]))
    return lines


def clip_lines(lines: list[np.ndarray], lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The runs of each polyline inside the box [lo, hi] (a cut-away of the head)."""
    out = []
    for line in lines:
        inside = np.all((line >= lo) & (line <= hi), axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(int), [0]])))
        out += [line[i:j] for i, j in zip(edges[::2], edges[1::2], strict=True) if j - i > 1]
    return out


def camera_azimuth(points: np.ndarray) -> float:
    """Camera azimuth [deg] looking across the arm's plane at the penetrations' mean azimuth."""
    ang = np.arctan2(points[:, 1], points[:, 0])
    mean = math.atan2(float(np.sin(ang).sum()), float(np.cos(ang).sum()))
    return math.degrees(mean) - 70.0


# --- instants --------------------------------------------------------------------------------


def parse_times(text: str | None) -> list[float] | None:
    """--times 'T1,T2,...' as numbers [s] (range checked later against the trajectory)."""
    if text is None:
        return None
    values = []
    for item in text.split(","):
        try:
            v = float(item)
        except ValueError:
            raise UserError(f"--times {text}: {item.strip()!r} is not a number of seconds"
                            ) from None
        if not math.isfinite(v):
            raise UserError(f"--times {text}: {item.strip()!r} is not a finite time")
        values.append(v)
    if len(values) > MAX_INSTANTS:
        raise UserError(f"--times {text}: at most {MAX_INSTANTS} instants, got {len(values)}")
    return values


def default_times(traj: Trajectory, count: int = 4) -> list[float]:
    """Middles of ``count`` dwells spread over the inspection (moves fill in if too few dwells)."""
    cands = [(on + off) / 2 for on, off, _ in traj.dwells]
    if len(cands) < count:
        cands += [(a[1] + b[0]) / 2 for a, b in zip(traj.dwells, traj.dwells[1:], strict=False)]
        cands.sort()
    if len(cands) < count:
        return list(np.linspace(0.0, traj.duration, count))
    pick = np.round(np.linspace(0, len(cands) - 1, count)).astype(int)
    return [cands[i] for i in pick]


def sample_indices(traj: Trajectory, times: Sequence[float]) -> list[int]:
    """Nearest sample of each time; a time outside [0, duration] is a UserError."""
    out = []
    for t in times:
        if t < 0 or t > traj.duration + 1e-9:
            raise UserError(f"--times: {t:g} s is outside the inspection "
                            f"[0, {traj.duration:.3f}] s")
        out.append(int(np.clip(round(t / traj.dt), 0, traj.samples - 1)) if traj.dt else 0)
    return out


# --- drawing ---------------------------------------------------------------------------------


def view_bounds(scenario: Scenario, traj: Trajectory, Q: np.ndarray, margin: float = 0.12
                ) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) [m] around everything drawn over the inspection, inside the head's box."""
    head, p = scenario.head, scenario.robot.params()
    ks = frame_indices(traj)
    pts = [np.array([pen.C for pen in traj.points]), arm_polyline(Q[:, ks], p).reshape(-1, 3)]
    z = evaluate("frame_axes", Q[:, ks], p).reshape(3, 6, -1)[:, 1].T
    pts += [scenario.limits.d2[0] * z, scenario.limits.d2[1] * z,
            TABLE_RADIUS * np.array([[1, 1, 0], [-1, -1, 0]])]
    pts = np.concatenate(pts)
    lo = np.maximum(pts.min(axis=0) - margin, [-head.a, -head.a, 0.0])
    hi = np.minimum(pts.max(axis=0) + margin, [head.a, head.a, head.d + head.b])
    lo[2], hi[2] = 0.0, head.d + head.b
    return lo, hi


def setup_axes(ax: Axes3D, scenario: Scenario, traj: Trajectory,
               bounds: tuple[np.ndarray, np.ndarray]) -> None:
    """Head wireframe (clipped to ``bounds``: a cut-away), labels, equal scales, camera."""
    lo, hi = bounds
    wire = Line3DCollection(clip_lines(head_lines(scenario.head), lo, hi), colors=COLORS["head"],
                            linewidths=0.5, alpha=0.5)
    ax.add_collection3d(wire)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.1)
    ax.set_xlabel("x0 [m]", labelpad=-6, fontsize=8)
    ax.set_ylabel("y0 [m]", labelpad=-6, fontsize=8)
    ax.set_zlabel("z0 [m]", labelpad=-6, fontsize=8)
    ax.tick_params(labelsize=6, pad=-3)
    C = np.array([pen.C for pen in traj.points])
    ax.view_init(elev=18, azim=camera_azimuth(C))
    for pane in (ax.xaxis.pane, ax.yaxis.pane, ax.zaxis.pane):
        pane.set_facecolor((0.97, 0.97, 0.97, 1.0))


def draw_machine(ax: Axes3D, geo: MachineGeometry) -> dict[str, Any]:
    """Draw one configuration; returns the artists by name (Line3D or Poly3DCollection)."""
    disk = Poly3DCollection([geo.table], facecolor=COLORS["table"], edgecolor="k", lw=0.6,
                            alpha=0.35)
    ax.add_collection3d(disk)
    art: dict[str, Any] = {"table": disk}
    styles = {
        "axis": dict(color=COLORS["axis"], lw=2.0, ls="--"),
        "column": dict(color=COLORS["column"], lw=4.0, solid_capstyle="butt"),
        "links": dict(color=COLORS["links"], lw=3.0, marker="o", ms=3.5, mfc="k", mec="k"),
        "probe": dict(color=COLORS["probe"], lw=5.0, solid_capstyle="butt"),
        "probe_axis": dict(color=COLORS["probe_axis"], lw=1.0, ls=":"),
    }
    for name, style in styles.items():
        pts = getattr(geo, name)
        (art[name],) = ax.plot(*pts.T, **style)
    (art["carriage"],) = ax.plot(*geo.column[:1].T, color=COLORS["carriage"], marker="s", ms=6,
                                 ls="none")
    return art


def update_machine(art: dict[str, Any], geo: MachineGeometry) -> None:
    """Move the artists of ``draw_machine`` to another configuration."""
    art["table"].set_verts([geo.table])
    for name in ("axis", "column", "links", "probe", "probe_axis"):
        pts = getattr(geo, name)
        art[name].set_data_3d(*pts.T)
    art["carriage"].set_data_3d(*geo.column[:1].T)


def draw_penetrations(ax: Axes3D, traj: Trajectory, k: int) -> dict[str, Any]:
    """Penetrations: visited, pending and the current one highlighted."""
    C = np.array([pen.C for pen in traj.points])
    art = {
        "pending": ax.plot([], [], [], ls="none", marker="o", ms=3.5, mfc="none",
                           mec=COLORS["pending"], mew=0.8)[0],
        "visited": ax.plot([], [], [], ls="none", marker="o", ms=3.5,
                           color=COLORS["visited"])[0],
        "current": ax.plot([], [], [], ls="none", marker="o", ms=10, mfc="none",
                           mec=COLORS["current"], mew=1.3)[0],
    }
    update_penetrations(art, traj, k, C)
    return art


def update_penetrations(art: dict[str, Any], traj: Trajectory, k: int, C: np.ndarray) -> None:
    cur = int(traj.penetration[k])
    done = np.arange(len(C)) < cur
    if traj.contact[k]:
        done[cur] = True
    art["pending"].set_data_3d(*C[~done].T)
    art["visited"].set_data_3d(*C[done].T)
    art["current"].set_data_3d(*C[cur:cur + 1].T)


def title(traj: Trajectory, Q: np.ndarray, k: int) -> str:
    state = "in contact" if traj.contact[k] else "moving"
    return (f"t = {traj.t[k]:.2f} s, penetration {int(traj.penetration[k])} ({state})\n"
            f"d2 = {Q[1, k]:.3f} m")


def closest_joint(scenario: Scenario, q: np.ndarray) -> tuple[int, float]:
    """The joint (3, 4 or 5) nearest the head's surface at pose q, and its clearance [m]."""
    c = clearances(q, scenario.robot.params(), scenario.head)
    return int(3 + np.argmin(c)), float(c.min())


def _legend(fig: plt.Figure, ncol: int = 5, fontsize: float = 8) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [
        Patch(facecolor=COLORS["table"], edgecolor="k", alpha=0.5, label="rotary table θ1"),
        Line2D([], [], color=COLORS["axis"], lw=2, ls="--", marker="s",
               label="linear axis d2 (stroke), carriage"),
        Line2D([], [], color=COLORS["column"], lw=4, label="column L1"),
        Line2D([], [], color=COLORS["links"], lw=3, marker="o", ms=3.5, mfc="k", mec="k",
               label="IGUS links L2, L3, L4"),
        Line2D([], [], color=COLORS["probe"], lw=5, label="probe (dotted: its axis)"),
        Line2D([], [], color=COLORS["visited"], ls="none", marker="o", ms=4,
               label="penetration done"),
        Line2D([], [], color=COLORS["pending"], ls="none", marker="o", ms=4, mfc="none",
               label="penetration to do"),
        Line2D([], [], color=COLORS["current"], ls="none", marker="o", ms=8, mfc="none",
               mew=1.5, label="current penetration"),
        Line2D([], [], color="C1", ls="none", marker="o", ms=8, mfc="none", mew=1.6,
               label="joint closest to the head"),
        Line2D([], [], color=COLORS["head"], lw=0.8, label="head, inner surface (cut away)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=fontsize,
               frameon=False, columnspacing=1.2, handlelength=2.2)


def figure_title(scenario: Scenario, branch: tuple[int, int]) -> str:
    case = case_label(scenario)
    return (f"NDT manipulator inside the VVER-1000 upper head — OCP solution, branch "
            f"{list(branch)}, {case}, contact force {scenario.task.force:g} N")


def draw_instants(scenario: Scenario, traj: Trajectory, Q: np.ndarray, ks: Sequence[int],
                  branch: tuple[int, int] = (1, 1)) -> tuple[plt.Figure, list[dict[str, Any]]]:
    """The grid of instants; returns the figure and, per panel, the machine's artists."""
    p = scenario.robot.params()
    cols = 1 if len(ks) == 1 else 2
    rows = math.ceil(len(ks) / cols)
    fig = plt.figure(figsize=(6.0 * cols, 5.4 * rows + 0.8))
    bounds = view_bounds(scenario, traj, Q)
    drawn = []
    for n, k in enumerate(ks):
        ax = fig.add_subplot(rows, cols, n + 1, projection="3d")
        setup_axes(ax, scenario, traj, bounds)
        draw_penetrations(ax, traj, k)
        drawn.append(draw_machine(ax, machine_geometry(Q[:, k], p, scenario.limits.d2, bounds)))
        joint, gap = closest_joint(scenario, Q[:, k])
        origin = evaluate("frame_origins", Q[:, k], p).reshape(3, 6)[:, joint - 1]
        ax.plot(*origin[:, None], ls="none", marker="o", ms=9, mfc="none", mec="C1", mew=1.6)
        ax.set_title(f"{title(traj, Q, k)}, closest to the head: joint {joint}, {gap:.3f} m",
                     fontsize=10, y=0.97)
    fig.suptitle(figure_title(scenario, branch), fontsize=11)
    _legend(fig)
    bottom = 0.8 / (5.4 * rows + 0.8)
    fig.subplots_adjust(left=0.0, right=0.97, top=1 - 0.5 / (5.4 * rows + 0.8),
                        bottom=bottom, wspace=0.02, hspace=0.06)
    return fig, drawn


def frame_indices(traj: Trajectory, step: float = FRAME_STEP) -> np.ndarray:
    """One sample per ``step`` seconds of trajectory, ending on the last sample."""
    stride = max(1, round(step / traj.dt)) if traj.dt else 1
    ks = np.arange(0, traj.samples, stride)
    return ks if ks[-1] == traj.samples - 1 else np.append(ks, traj.samples - 1)


def animate(scenario: Scenario, traj: Trajectory, Q: np.ndarray, path: Path,
            branch: tuple[int, int] = (1, 1), quiet: bool = False,
            on_frame: Callable[[int, MachineGeometry], None] | None = None) -> int:
    """Write the GIF of the whole inspection to ``path``; returns the number of frames.
    ``on_frame(k, geometry)`` is called with what each frame draws (for tests)."""
    p = scenario.robot.params()
    ks = frame_indices(traj)
    fig = plt.figure(figsize=(7.2, 6.8))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    bounds = view_bounds(scenario, traj, Q)
    setup_axes(ax, scenario, traj, bounds)
    C = np.array([pen.C for pen in traj.points])
    pens = draw_penetrations(ax, traj, int(ks[0]))
    art = draw_machine(ax, machine_geometry(Q[:, ks[0]], p, scenario.limits.d2, bounds))
    tips = arm_polyline(Q[:, ks], p)[:, -1]
    (trace,) = ax.plot([], [], [], color=COLORS["path"], lw=0.8, alpha=0.7)
    fig.suptitle(figure_title(scenario, branch).replace(" — ", "\n")
                 + f" ({FRAME_STEP * FPS:g}x real time)", fontsize=9, y=0.99)
    clock = fig.text(0.5, 0.895, "", ha="center", fontsize=10)
    _legend(fig, ncol=3, fontsize=7)
    fig.subplots_adjust(left=0.0, right=0.98, top=0.97, bottom=0.1)
    progress = Progress("view", len(ks), unit="frames", quiet=quiet,
                        every=0.5 if sys.stderr.isatty() else 5.0)

    def update(n: int) -> None:
        k = int(ks[n])
        geo = machine_geometry(Q[:, k], p, scenario.limits.d2, bounds)
        update_machine(art, geo)
        update_penetrations(pens, traj, k, C)
        trace.set_data_3d(*tips[: n + 1].T)
        clock.set_text(title(traj, Q, k).replace("\n", ", "))
        if on_frame is not None:
            on_frame(k, geo)

    # The writer's own loop: FuncAnimation.save would draw every frame twice.
    writer = PillowWriter(fps=FPS)
    with writer.saving(fig, str(path), GIF_DPI):
        for n in range(len(ks)):
            update(n)
            writer.grab_frame()
            progress.update(n + 1)
    plt.close(fig)
    return len(ks)


# --- command ---------------------------------------------------------------------------------


def main(args: argparse.Namespace) -> int:
    from ocp.methods import optimal

    times = parse_times(args.times)
    sc = load(args.env, tuple(args.set or ()))
    try:
        traj = plan(sc)
    except PlanningError as exc:
        raise UserError(f"cannot plan the inspection: {exc}") from None
    ks = sample_indices(traj, times if times is not None else default_times(traj))
    out = check_out_dir(Path(args.out), whole=False)
    names = ["view.png", *(["inspection.gif"] if args.animate else [])]
    check_destinations(out, names)
    if not args.quiet:
        print(f"view: solving the OCP ({traj.samples} samples)", file=sys.stderr, flush=True)
    sol = optimal.solve(traj, sc, quiet=True)
    if not sol.ok:
        # what this run would have drawn, of an earlier run, is no picture of this scenario
        stale = [out / n for n in names if (out / n).is_file()]
        for path in stale:
            path.unlink()
        removed = f" (removed the earlier {', '.join(p.name for p in stale)})" if stale else ""
        raise UserError(f"ocp failed, nothing drawn{removed}: {sol.status}", 1)
    with Staging(out, merge=True) as stage:
        fig, _ = draw_instants(sc, traj, sol.Q, ks, sol.branch)
        write_png(fig, stage.path(names[0]), PNG_DPI)
        plt.close(fig)
        if args.animate:
            animate(sc, traj, sol.Q, stage.path(names[1]), sol.branch, args.quiet)
        written = stage.commit()
    if not args.quiet:
        for path in written:
            print(f"wrote {path}", file=sys.stderr)
    return 0


__all__ = ["MachineGeometry", "arm_polyline", "draw_instants", "machine_geometry", "main"]
