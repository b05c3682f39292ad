"""The PNG figures of the scenarios (matplotlib, no display needed).  A figure is drawn only
where its result folder writes (rank 0 under MPI), and matplotlib is imported then."""

from __future__ import annotations

import numpy as np

from .. import parallel
from ..errors import GelsurfError


def require_finite(series, time_key, unit="s", what=""):
    """GelsurfError naming the column of ``series`` (a dict of equally long columns) and the
    first of its times ``series[time_key]`` (in ``unit``) where a value is not finite: no
    figure is drawn from such data.  ``what`` names the series in the message."""
    times = np.asarray(series[time_key], dtype=float)
    for key, values in series.items():
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float)))
        if bad.size:
            raise GelsurfError(f"{what}{key} is not finite from {time_key} = {times[bad[0]]:.6g} {unit} on "
                               f"({np.asarray(values)[bad[0]]}): no valid result, the run failed")


def figure(**kwargs):
    """A matplotlib Figure of its own (no pyplot state, no display; PNG through Agg)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def free_swelling(series, tau, target, out, name):
    """Stretch and bath potential against t / (L^2/c_v), with the `eq:chemeq2` asymptote."""
    require_finite(series, "t")
    if not out.writes:
        return
    fig = figure(figsize=(10, 4))
    ax, bx = fig.subplots(1, 2)
    t = [ti / tau for ti in series["t"]]
    ax.semilogx(t, series["stretch"], "o-", ms=3, label="finite elements: $(V/V_0)^{1/3}$")
    ax.axhline(target, color="k", ls="--", label="free-swelling equilibrium (eq. chemeq2)")
    ax.set_xlabel("$t\\,c_v/L^2$")
    ax.set_ylabel("stretch $\\lambda$ from the reference state")
    ax.legend()
    ax.set_title("gel relaxing to a new bath")
    bx.semilogx(t, series["mu_bath"], "-", color="C1")
    bx.set_xlabel("$t\\,c_v/L^2$")
    bx.set_ylabel("bath chemical potential $\\mu_e$ [J/mol]")
    bx.set_title("bath exchange")
    fig.tight_layout()
    out.save_figure(fig, name, dpi=120)


def model(series, out, name):
    """A model file's histories: volume ratio (and the membranes' mean thickness stretch), the
    solvent, and the solutes' released percent, against time."""
    require_finite(series, "t_s")
    if not out.writes:
        return
    released = [key for key in series if key.endswith("_released_percent")]
    fig = figure(figsize=(15 if released else 10, 4))
    ax, bx, *cx = fig.subplots(1, 3 if released else 2)
    ax.semilogx(series["t_s"], series["volume_ratio"], "o-", ms=3, label="$V/V_0$")
    for key in (key for key in series if key.endswith("_thickness_stretch_mean")):
        ax.semilogx(series["t_s"], series[key], "s--", ms=3, label=f"{key.replace('_', ' ', 1).split('_')[0]}: "
                                                                     "mean $\\delta$")
    ax.set_ylabel("ratio")
    ax.legend()
    bx.semilogx(series["t_s"], series["solvent_mol"], "-", color="C1")
    bx.set_ylabel("solvent in the gel [mol]")
    for key in released:
        cx[0].plot(np.asarray(series["t_s"]) / 3600, series[key], "-", label=key.removesuffix("_released_percent"))
    if released:
        cx[0].set_xlabel("time [h]")
        cx[0].set_ylabel("released [%]")
        cx[0].legend()
    for axis in (ax, bx):
        axis.set_xlabel("time [s]")
    fig.tight_layout()
    out.save_figure(fig, name, dpi=120)


def _vertex_values(problem, cf, faces):
    """(points, triangles, values): ``cf`` interpolated (P1) at the mesh's vertices, with the
    triangles of the axisymmetric mesh itself or, in 3-D, of the boundary ``faces`` (a
    quadrilateral as two)."""
    import ngsolve as ng

    mesh = problem.mesh
    vertex_field = ng.GridFunction(ng.H1(mesh, order=1))
    vertex_field.Set(cf)
    points = np.array([v.point for v in mesh.vertices]).reshape(-1, mesh.dim)
    elements = mesh.Elements(ng.VOL) if problem.kin.axisymmetric else (
        el for el in mesh.Elements(ng.BND) if el.mat in faces)
    polygons = [[v.nr for v in el.vertices] for el in elements]
    triangles = [[p[0], a, b] for p in polygons for a, b in zip(p[1:-1], p[2:])]
    parts = parallel.gather((points, triangles, vertex_field.vec.FV().NumPy()[: mesh.nv].copy()), mesh)
    # under MPI each rank's part, in its own vertex numbering (shared vertices appear once per rank)
    offsets = np.cumsum([0] + [len(part[0]) for part in parts])
    return (np.concatenate([part[0] for part in parts]),
            [[offset + v for v in triangle] for part, offset in zip(parts, offsets) for triangle in part[1]],
            np.concatenate([part[2] for part in parts]))


def section_values(problem, cf):
    """(r, z, triangles, values) of ``cf`` on the r–z section: the mesh itself in the
    axisymmetric mode, the symmetry face y = 0 of the 1/8 disk in 3-D."""
    points, triangles, values = _vertex_values(problem, cf, ("ysym",))
    r, z = points[:, 0], points[:, 1 if problem.kin.axisymmetric else 2]
    return r, z, np.array(triangles), values


def drug_release(series, snapshots, out, name):
    """The paper's Figure fig:drug: released percent of both modes on one axis, and the
    drug concentration c_dr on the r–z section at several times for each mode."""
    for mode in series:  # (a field c_dr that is not finite makes its released percent so)
        require_finite(series[mode], "t_h", "h", what=f"the {mode} mode's ")
    if not out.writes:
        return
    import matplotlib.tri as mtri
    from matplotlib.ticker import MaxNLocator

    modes = list(series)
    hours = sorted(next(iter(snapshots.values())))
    fig = figure(figsize=(14, 3 + 1.6 * len(modes)))
    grid = fig.add_gridspec(len(modes), len(hours) + 2)
    ax = fig.add_subplot(grid[:, :2])
    for mode, style in zip(modes, ("-", "--")):
        ax.plot(series[mode]["t_h"], series[mode]["released_percent"], style, label=mode)
    ax.set_xlabel("time [h]")
    ax.set_ylabel("drug released [%]")
    ax.legend()
    ax.grid(alpha=0.3)
    first = None  # the sections share their axes, ticked on the left column and the bottom row only
    for row, mode in enumerate(modes):
        for col, hour in enumerate(hours):
            r, z, triangles, values = snapshots[mode][hour]
            bx = fig.add_subplot(grid[row, col + 2], sharex=first, sharey=first)
            if first is None:
                first = bx
                bx.yaxis.set_major_locator(MaxNLocator(3))
            tc = bx.tricontourf(mtri.Triangulation(r * 1e3, z * 1e3, triangles), values,
                                levels=np.linspace(0, 1, 11), extend="both", cmap="viridis")
            bx.set_title(f"{mode}, {hour:g} h", fontsize=9, y=1.0)  # placed, not fitted above the tick labels
            bx.set_aspect("auto")
            left, bottom = col == 0, row == len(modes) - 1
            bx.tick_params(labelsize=7, labelleft=left, labelbottom=bottom, left=left, bottom=bottom)
            if col == 0:
                bx.set_ylabel("z [mm]", fontsize=8)
            if row == len(modes) - 1:
                bx.set_xlabel("r [mm]", fontsize=8)
    fig.colorbar(tc, ax=fig.axes[1:], label="$c_{dr}$", shrink=0.8)
    out.save_figure(fig, name, dpi=110)


MODEL_STYLES = {"analytic": ("k", "-.", "analytic bilayer"), "full3d": ("C0", "-", "full 3-D bilayer"),
                "membrane": ("C3", "--", "membrane (swelling surface)")}


def bilayer_comparison(columns, models, out, name):
    """The paper's Figure fig:compmemb3d: Lambda_o and kappa of the crawler's axis against chi_s."""
    if not out.writes:
        return
    fig = figure(figsize=(10, 4))
    ax, bx = fig.subplots(1, 2)
    for m in models:
        color, style, label = MODEL_STYLES[m]
        ax.plot(columns["chi_s"], columns[f"Lambda_o_{m}"], style, color=color, marker="o", ms=3, label=label)
        bx.plot(columns["chi_s"], columns[f"kappa_{m}_per_m"], style, color=color, marker="o", ms=3, label=label)
    ax.set_xlabel("coating mixing parameter $\\chi_s$")
    ax.set_ylabel("axis stretch $\\Lambda_o$")
    bx.set_xlabel("coating mixing parameter $\\chi_s$")
    bx.set_ylabel("axis curvature $\\kappa$ [1/m]")
    ax.legend()
    fig.tight_layout()
    out.save_figure(fig, name, dpi=120)


def crawler(series, snapshots, length, out, name):
    """The paper's Figure fig:crawler: snapshots of the deformed beam (side view, coloured
    by the longitudinal stretch) over the last cycle, on one x axis so that the advance
    shows, and x_p/L, x_a/L - 1 and T against t/tau."""
    if not out.writes:
        return
    times = sorted(snapshots)
    fig = figure(figsize=(13, 4.5), layout="constrained")
    grid = fig.add_gridspec(len(times), 2, width_ratios=(1.2, 1))
    values = np.concatenate([snapshots[s]["stretch"].ravel() for s in times])
    low, high = np.percentile(values, (1, 99))  # not the coating's edge corners, where it peaks
    xs = np.concatenate([snapshots[s]["x_m"].ravel() for s in times]) * 1e3
    axes = []
    for row, s in enumerate(times):
        ax = fig.add_subplot(grid[row, 0])
        snap = snapshots[s]
        image = ax.pcolormesh(1e3 * snap["x_m"], 1e3 * snap["z_m"], snap["stretch"], shading="gouraud",
                              vmin=low, vmax=max(high, low + 1e-9), cmap="coolwarm")
        ax.set_xlim(xs.min() - 0.2, xs.max() + 0.2)
        ax.set_aspect("equal")
        ax.set_ylabel(f"t/τ = {s:g}", fontsize=8)
        ax.tick_params(labelsize=7)
        if row < len(times) - 1:
            ax.set_xticklabels([])
        axes.append(ax)
    axes[-1].set_xlabel("x [mm]  (z [mm] up)")
    fig.colorbar(image, ax=axes, location="left", label="longitudinal stretch $\\lambda$", shrink=0.8)
    bx = fig.add_subplot(grid[:, 1])
    t = np.asarray(series["t_over_tau"])
    bx.plot(t, np.asarray(series["x_p_m"]) / length, "-", color="C0", label="$x_p/L$ (posterior)")
    bx.plot(t, np.asarray(series["x_a_m"]) / length - 1, "-", color="C3", label="$x_a/L - 1$ (anterior)")
    bx.set_xlabel("$t/\\tau$")
    bx.set_ylabel("edge position / $L$")
    bx.legend(loc="upper left")
    tx = bx.twinx()
    tx.plot(t, series["T_K"], "k--", lw=1)
    tx.set_ylabel("T [K] (dashed)")
    out.save_figure(fig, name, dpi=110)


# --- spreading (docs/theory.md#spreading) -----------------------------------------------


def _snapshot(x, y, triangles, values, axes):
    """``{"x", "y", "triangles", "values", "axes"}`` (JSON-able lists) of the vertices the
    triangles use, a value that is not finite (e.g. the hoop stretch u_r/r = 0/0 on the axis)
    replaced by the nearest vertex's."""
    used, triangles = np.unique(np.asarray(triangles), return_inverse=True)
    x, y, values = np.asarray(x)[used], np.asarray(y)[used], np.asarray(values)[used]
    good = np.isfinite(values)
    for k in np.flatnonzero(~good):
        values[k] = values[np.argmin(np.where(good, np.hypot(x - x[k], y - y[k]), np.inf))]
    return {"x": x.tolist(), "y": y.tolist(), "triangles": triangles.reshape(-1, 3).tolist(),
            "values": values.tolist(), "axes": list(axes)}


def spreading_views(problem, cf, r, top_values, angles=19):
    """The two views of the paper's Figure fig:spread, ``{"top_field", "section_field"}`` (see
    :func:`_snapshot`): ``cf`` on the vertical section through the axis (the r–z mesh in the
    axisymmetric mode, the face y = 0 of the 3-D quarter) and on the top surface (the faces top
    and supply in 3-D; in the axisymmetric mode ``top_values``, its values at the radii ``r``, revolved
    onto the quarter disc, a polar grid of ``angles`` rays)."""
    axisym = problem.kin.axisymmetric
    section = _snapshot(*section_values(problem, cf), ("r", "z") if axisym else ("x", "z"))
    if axisym:  # vertex i * angles + j at the radius r[i] and the angle theta[j]
        radius, theta = np.repeat(r, angles), np.tile(np.linspace(0, np.pi / 2, angles), len(r))
        k = (np.arange(len(r) - 1)[:, None] * angles + np.arange(angles - 1)).ravel()  # the cells' first corners
        cells = np.stack([k, k + angles, k + angles + 1, k, k + angles + 1, k + 1], axis=1).reshape(-1, 3)
        top = _snapshot(radius * np.cos(theta), radius * np.sin(theta), cells, np.repeat(top_values, angles),
                        ("x", "y"))
    else:
        points, triangles, values = _vertex_values(problem, cf, ("top", "supply"))
        top = _snapshot(points[:, 0], points[:, 1], triangles, values, ("x", "y"))
    return {"top_field": top, "section_field": section}


def _spreading_field(ax, snapshot, title, vmin=None, vmax=None):
    import matplotlib.tri as mtri

    tri = mtri.Triangulation(np.array(snapshot["x"]) * 1e6, np.array(snapshot["y"]) * 1e6,
                             np.array(snapshot["triangles"]))
    shade = ax.tripcolor(tri, np.array(snapshot["values"]), shading="gouraud", cmap="viridis", vmin=vmin, vmax=vmax)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{snapshot['axes'][0]} [µm]")
    ax.set_ylabel(f"{snapshot['axes'][1]} [µm]")
    ax.set_title(title)
    return shade


SECTION_HEIGHT = 0.35  # of the vertical section's panel, the top view's being 1


def _ds(ds_over_d):
    """The label of Ds = ``ds_over_d`` D: "Ds = D", "Ds = 10 D", ..."""
    return "$D_s$ = D" if ds_over_d == 1 else f"$D_s$ = {ds_over_d:g} D"


def _spreading_views(fig, top_cell, section_cell, views, label, vmin=None, vmax=None):
    """J of one run on the top surface above the vertical section through the axis (one r axis),
    the section's upper quarter, where the liquid is, stretched in z.  The cells' heights are in
    the ratio 1 : SECTION_HEIGHT."""
    ax = fig.add_subplot(top_cell)
    shade = _spreading_field(ax, views["top_field"], f"J at t = τ, {label}: top surface", vmin, vmax)
    bx = fig.add_subplot(section_cell, sharex=ax)
    _spreading_field(bx, views["section_field"], "vertical section, upper quarter", vmin, vmax)
    top = 1e6 * max(views["section_field"]["y"])
    bx.set_aspect("auto")
    bx.set_box_aspect(SECTION_HEIGHT)  # as wide as the top view
    bx.set_ylim(0.75 * top, top)
    return shade, [ax, bx]


def spreading_run(views, series, r, J_top, z, J_axis, ds_over_d, out, name):
    """One spreading run: J at t = tau on the top surface and the vertical section (the views
    of the paper's fig:spread), J along the surface and through the thickness on the axis, and
    the uptake split (membrane / body) against time."""
    if not out.writes:
        return
    fig = figure(figsize=(15, 5), layout="constrained")
    grid = fig.add_gridspec(2, 3, height_ratios=(1, SECTION_HEIGHT))
    shade, axes = _spreading_views(fig, grid[0, 0], grid[1, 0], views, _ds(ds_over_d))
    fig.colorbar(shade, ax=axes, label="J")
    bx, cx = fig.add_subplot(grid[:, 1]), fig.add_subplot(grid[:, 2])
    bx.plot(np.asarray(r) * 1e6, J_top, label="top surface (vs r)")
    bx.plot(np.asarray(z) * 1e6, J_axis, label="through the thickness on the axis (vs z)")
    bx.set_xlabel("r or z [µm]")
    bx.set_ylabel("J at t = τ")
    bx.legend(fontsize=8)
    t = series["t"]
    cx.plot(t, series["supplied_over_V"], "k--", label="supplied")
    cx.plot(t, series["membrane_over_V"], label="in the membrane")
    cx.plot(t, series["body_over_V"], label="in the body")
    cx.set_xlabel("t [s]")
    cx.set_ylabel("solvent taken up / V")
    cx.legend(fontsize=8)
    out.save_figure(fig, name, dpi=110)


def spreading(runs, out, name):
    """The paper's Figure fig:spread: J at t = tau on the top surface and the vertical section
    for the smallest and the largest Ds of the sweep (one colour scale), and the uptake split
    (membrane solid, body dashed) against time for every Ds."""
    if not out.writes:
        return
    import csv
    import json

    runs = sorted(runs, key=lambda run: run["Ds_over_D"])
    ends = [runs[0]] + runs[1:][-1:]  # the smallest and the largest Ds
    views = [json.loads((out.path / run["directory"] / "J_tau.json").read_text()) for run in ends]
    values = [v for view in views for key in ("top_field", "section_field") for v in view[key]["values"]]
    fig = figure(figsize=(4.5 * len(ends) + 5, 5.5), layout="constrained")
    grid = fig.add_gridspec(2, len(ends) + 1, height_ratios=(1, SECTION_HEIGHT), width_ratios=(*[1] * len(ends), 1.1))
    axes = []
    for col, (run, view) in enumerate(zip(ends, views)):
        shade, pair = _spreading_views(fig, grid[0, col], grid[1, col], view, _ds(run["Ds_over_D"]),
                                       min(values), max(values))
        axes += pair
    fig.colorbar(shade, ax=axes, label="J at t = τ")
    cx = fig.add_subplot(grid[:, -1])
    for k, run in enumerate(runs):
        with open(out.path / run["directory"] / "timeseries.csv") as fh:
            rows = list(csv.DictReader(fh))
        t = [float(row["t"]) for row in rows]
        for key, style, label in (("membrane_over_V", "-", _ds(run["Ds_over_D"])), ("body_over_V", "--", None)):
            cx.plot(t, [100 * float(row[key]) for row in rows], style, color=f"C{k}", label=label)
    cx.plot([], [], "k-", label="membrane")
    cx.plot([], [], "k--", label="body")
    cx.set_xlabel("t [s]")
    cx.set_ylabel("solvent taken up [% of V]")
    cx.set_title("uptake split")
    cx.legend(fontsize=8)
    out.save_figure(fig, name, dpi=110)


def spreading_sweep(runs, out, name):
    """The sweep over Ds (the trend of the paper's fig:spread): J_max, the surface front's radius
    and the membrane's share of the uptake at t = tau against Ds / D."""
    if not out.writes:
        return
    runs = sorted(runs, key=lambda run: run["Ds_over_D"])
    ds = [run["Ds_over_D"] for run in runs]
    fig = figure(figsize=(12, 3.5), layout="constrained")
    for ax, key, label in zip(fig.subplots(1, 3), ("J_max", "front_radius_um", "membrane_share"),
                              ("largest J at t = τ", "front radius [µm]", "membrane's share of the uptake")):
        ax.semilogx(ds, [run[key] for run in runs], "o-")
        ax.set_xlabel("$D_s$ / D")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    out.save_figure(fig, name, dpi=110)
