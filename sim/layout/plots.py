"""PNG pictures of fixture layouts (thesis Figs. 4.5-4.9) and reconfiguration paths (Fig. 3.4).

Figures are drawn on a bare :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no
global backend switch, nothing shown on screen), so the module is safe in servers and tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from sim.hexapod.kinematics import check_pose
from skills.rotations import transform_from_pose

from .collisions import CollisionReport, verify_layout
from .geometry_shapes import BASE_PLATE_THICKNESS, TOP_PLATE_THICKNESS, pieces_from_workpiece
from .paths import ReconfigurationPlan, RouteCheck
from .verify import top_plates

FloatArray = NDArray[np.float64]

#: Colours of the hexapods (cycled).
HEXAPOD_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
WORKPIECE_COLOUR = "0.55"
#: Views: (name, horizontal axis index, vertical axis index).
VIEWS = (("top view", 0, 1), ("side view", 0, 2))


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    FigureCanvasAgg(fig)
    fig.savefig(p, format="png", dpi=110)
    return p


def _hull2d(points: FloatArray) -> FloatArray:
    """Outline of a 2-D point set (counter-clockwise), or the points when degenerate."""
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return points


def _disk(T: FloatArray, radius: float, z_lo: float, z_hi: float, n: int = 32) -> FloatArray:
    """Points of a plate cylinder (n * 2, 3) in the world frame, axis = z of frame T."""
    az = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(az), radius * np.sin(az)], axis=1)
    pts = np.vstack([np.column_stack([ring, np.full(n, z)]) for z in (z_lo, z_hi)])
    return pts @ T[:3, :3].T + T[:3, 3]


def _draw_solid(ax: Axes, pts: FloatArray, h: int, v: int, **kw: Any) -> None:
    ax.add_patch(Polygon(_hull2d(pts[:, [h, v]]), closed=True, **kw))


def _draw_configuration(ax: Axes, problem: Any, bases: FloatArray, work2world: FloatArray,
                        tops: FloatArray, pieces: Sequence[Any], anchors: Sequence[FloatArray],
                        h: int, v: int, report: CollisionReport | None, workpiece: str) -> None:
    depth = 3 - h - v  # the axis out of the picture, towards the viewer: e_h x e_v
    toward = float(np.cross(np.eye(3)[h], np.eye(3)[v])[depth])
    items: list[tuple[float, Any]] = []
    for piece in pieces:
        pts = piece.vertices @ work2world[:3, :3].T + work2world[:3, 3]
        items.append((float(pts[:, depth].mean()), ("solid", pts, {
            "facecolor": WORKPIECE_COLOUR, "edgecolor": "0.3", "alpha": 0.45, "lw": 0.6})))
    for i, hx in enumerate(problem.hexapods):
        geom = hx.geometry
        colour = HEXAPOD_COLOURS[i % len(HEXAPOD_COLOURS)]
        B = transform_from_pose(bases[i])
        Tw = B @ tops[i]
        bj = geom.base_joints @ B[:3, :3].T + B[:3, 3]
        tj = geom.top_joints @ Tw[:3, :3].T + Tw[:3, 3]
        base_pts = _disk(B, geom.base_plate_radius, -BASE_PLATE_THICKNESS, 0.0)
        top_pts = _disk(Tw, geom.top_plate_radius, 0.0, TOP_PLATE_THICKNESS)
        items.append((float(base_pts[:, depth].mean()), ("solid", base_pts, {
            "facecolor": colour, "edgecolor": colour, "alpha": 0.25, "lw": 1.0})))
        items.append((float(top_pts[:, depth].mean()), ("solid", top_pts, {
            "facecolor": colour, "edgecolor": "k", "alpha": 0.6, "lw": 0.8})))
        for k in range(6):
            seg = np.stack([bj[k], tj[k]])
            items.append((float(seg[:, depth].mean()), ("leg", seg, {"color": colour})))
        items.append((toward * 1e9, ("label", B[:3, 3], {"text": hx.name, "color": colour})))
    # Painter's order: far things first.
    for _, (kind, data, kw) in sorted(items, key=lambda it: toward * it[0]):
        if kind == "solid":
            _draw_solid(ax, data, h, v, **kw)
        elif kind == "leg":
            ax.plot(data[:, h], data[:, v], color=kw["color"], lw=2.2, solid_capstyle="round")
        else:
            ax.annotate(kw["text"], (data[h], data[v]), color=kw["color"], fontsize=8,
                        ha="center", va="top", xytext=(0, -4), textcoords="offset points",
                        fontweight="bold")
    for a in anchors:
        p = work2world[:3, :3] @ a[:3, 3] + work2world[:3, 3]
        ax.plot(p[h], p[v], marker="v", color="k", ms=4, ls="none")
    if report is not None:
        for pd in report.violations:
            if pd.workpiece == workpiece:
                q = 0.5 * (pd.point_part + pd.point_piece)
                ax.plot(q[h], q[v], marker="x", color="red", ms=9, mew=2.2, ls="none")


def plot_layout(problem: Any, solution: Any, path: str | Path, *,
                collisions: bool | None = None,
                figsize: tuple[float, float] | None = None) -> Path:
    """Top and side views of every configuration, one column per workpiece (Figs. 4.5-4.9).

    Parameters
    ----------
    problem : LayoutProblem
        Geometry, anchors and collision shapes (pieces are drawn when present).
    solution : LayoutSolution
        Bases, workpiece poses and theta; top plates re-derived by (3.9).
    path : str or Path
        PNG file to write.
    collisions : bool, optional
        Mark colliding pairs (red crosses, exact FCL); default: when the workpieces have
        collision shapes.
    figsize : (float, float), optional
        Width and height of the figure (inches; default 4.2 M x 8.2). The 2 M views are laid
        out in the rows (1, 2 or 2 M) whose grid best fits that shape: a wide figure puts
        them side by side.

    Returns
    -------
    Path
        The written file.
    """
    bases = np.asarray(solution.bases)
    poses = np.asarray(solution.workpieces)
    theta = np.asarray(solution.theta)
    T = top_plates(problem, bases, poses, theta)
    pieces = [pieces_from_workpiece(w) for w in problem.workpieces]
    has_shapes = any(pieces)
    report = None
    if collisions if collisions is not None else has_shapes:
        report = verify_layout(problem, solution, pieces=pieces)
    M = problem.n_workpieces
    size = (4.2 * M, 8.2) if figsize is None else (float(figsize[0]), float(figsize[1]))
    # rows of the grid of (nearly square) views whose shape is closest to the figure's
    n_rows = min((2, 1, 2 * M), key=lambda r: abs(np.log(2 * M / r / r * size[1] / size[0])))
    fig = Figure(figsize=size)
    grid = fig.subplots(n_rows, 2 * M // n_rows, squeeze=False)
    # axes[view, workpiece]: the 2 x M grid itself, else each workpiece's views side by side
    axes = grid if n_rows == 2 else grid.ravel().reshape(M, 2).T
    everything = []
    for j, w in enumerate(problem.workpieces):
        W = transform_from_pose(poses[j])
        anchors = [transform_from_pose(a.pose) for a in w.anchors]
        for r, (view, h, v) in enumerate(VIEWS):
            ax = axes[r, j]
            _draw_configuration(ax, problem, bases, W, T[j], pieces[j], anchors, h, v, report,
                                w.name)
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)" if v == 1 else "z (m)")
            ax.grid(True, lw=0.3, alpha=0.5)
            ax.set_title(f"{w.name}: {view}", fontsize=10)
        for i, hx in enumerate(problem.hexapods):
            B = transform_from_pose(bases[i])
            everything.append(_disk(B, hx.geometry.base_plate_radius, -0.02, 0.0))
            everything.append(_disk(B @ T[j, i], hx.geometry.top_plate_radius, 0.0, 0.02))
        for piece in pieces[j]:
            everything.append(piece.vertices @ W[:3, :3].T + W[:3, 3])
    allpts = np.vstack(everything)
    lo, hi = allpts.min(axis=0) - 0.03, allpts.max(axis=0) + 0.03
    for r, (_, h, v) in enumerate(VIEWS):
        for j in range(M):
            axes[r, j].set_xlim(lo[h], hi[h])
            axes[r, j].set_ylim(lo[v], hi[v])
    status = getattr(solution, "status", "")
    title = f"Fixture layout ({status}, objective {getattr(solution, 'objective', np.nan):.4g})"
    if report is not None:
        title += f", min clearance {report.min_clearance * 1000:.1f} mm"
        if report.violations:
            title += f", {len(report.violations)} collision(s) (red x)"
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    return _save(fig, path)


def _route_panel(ax: Axes, route: RouteCheck, geom: Any, title: str) -> None:
    from sim.hexapod.kinematics import leg_lengths

    d = leg_lengths(geom, route.top2base)
    bad = np.zeros(route.times.shape[0], dtype=bool)
    for viol in check_pose(geom, route.top2base, tol=1e-9):
        if viol.sample is not None:
            bad[viol.sample] = True
    if bad.any():
        ax.fill_between(route.times, 0, 1, where=bad, transform=ax.get_xaxis_transform(),
                        color="red", alpha=0.12, lw=0, label="a limit violated")
    for k in range(6):
        ax.plot(route.times, d[:, k], lw=1.4, label=f"leg {k + 1}")
    lo, hi = geom.leg_length
    for b in (lo, hi):
        ax.axhline(b, color="k", ls="--", lw=1.0)
    n_seg = route.waypoints.shape[0] - 1
    for s in range(1, n_seg):
        ax.axvline(route.times[-1] * s / n_seg, color="0.5", ls=":", lw=0.8)
    span = hi - lo
    ax.set_ylim(min(lo - 0.1 * span, float(d.min()) - 0.01),
                max(hi + 0.1 * span, float(d.max()) + 0.01))
    ax.set_xlim(route.times[0], route.times[-1])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("leg length (m)")
    state = "valid" if route.valid else "VIOLATES"
    ax.set_title(f"{title}: {state}", fontsize=9, color="k" if route.valid else "red")
    ax.grid(True, lw=0.3, alpha=0.5)


def plot_leg_lengths(plan: ReconfigurationPlan, path: str | Path,
                     hexapods: Sequence[int] | None = None) -> Path:
    """Leg lengths along the direct path and the chosen path against their limits (Fig. 3.4).

    Parameters
    ----------
    plan : ReconfigurationPlan
        From :func:`sim.layout.paths.plan_reconfiguration`.
    path : str or Path
        PNG file to write.
    hexapods : sequence of int, optional
        Rows to draw (default every hexapod).

    Returns
    -------
    Path
        The written file. Left column: direct A -> B; right: the chosen route (via T0 by
        default), or the via-T0 route when the plan was refused. Dashed lines: d_min, d_max;
        red bands: samples where any limit (leg, joint angle, rotation) is violated.
    """
    rows = list(range(len(plan.hexapods))) if hexapods is None else list(hexapods)
    fig = Figure(figsize=(10.0, 2.6 * len(rows) + 0.6))
    axes = fig.subplots(len(rows), 2, squeeze=False)
    for r, i in enumerate(rows):
        hp = plan.hexapods[i]
        geom = plan.geometries[i]
        _route_panel(axes[r, 0], hp.direct, geom, f"{hp.hexapod} direct")
        chosen = hp.chosen or hp.via_neutral
        _route_panel(axes[r, 1], chosen, geom, f"{hp.hexapod} {chosen.name.replace('_', ' ')}")
    axes[0, 1].legend(fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(f"Reconfiguration {plan.from_workpiece} -> {plan.to_workpiece}: {plan.status}",
                 fontsize=11)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))
    return _save(fig, path)


def plot_plan(problem: Any, solution: Any, plan: ReconfigurationPlan, path: str | Path) -> Path:
    """Alias of :func:`plot_leg_lengths` with the CLI's argument order."""
    del problem, solution
    return plot_leg_lengths(plan, path)
