"""The crew's drawing sheet (A3 landscape, PDF and PNG): plan of the device over the
crossing, every template's profile with its dimensions, and the parts list."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes


def _title(ax, text: str, size: float) -> None:
    # A plain text at the top of the axes: set_title re-computes its position against
    # every tick label at each draw, a quarter of the sheet's drawing time.
    ax.text(0.5, 1.01, text, fontsize=size, ha="center", va="bottom", transform=ax.transAxes)


def _plan(ax, crossing, device, plates):
    x0, x1 = device.bar_x_range
    # 60 stations: the edges are straight or gently curved lines at the scale of the sheet
    xs = np.linspace(max(x0, crossing.x_extent[0]), min(x1, crossing.x_extent[1]), 60)
    # Running edges from the sections themselves: where the surface is within 14 mm of
    # its highest point (the gauge-line level), each rising and falling edge.
    edges = []
    for x in xs:
        s = crossing.section(x, max_step=1.0)
        y, z = s.surface[:, 0], s.surface[:, 1]
        top = z >= np.nanmax(z) - 14.0
        d = np.diff(top.astype(int))
        edges.append(np.concatenate([y[1:][d == 1], y[:-1][d == -1]]))
    px = np.concatenate([np.full(len(ys), x) for x, ys in zip(xs, edges)])
    ax.plot(px, np.concatenate(edges), ".", ms=1.5, color="0.3", label="running edges")
    ax.fill_between([x0, x1], device.bar_y_mm - device.bar_thickness_mm / 2,
                    device.bar_y_mm + device.bar_thickness_mm / 2, color="tab:blue", alpha=0.5,
                    label=f"bar {device.bar_length_mm:.0f} x {device.bar_height_mm:.0f} x "
                          f"{device.bar_thickness_mm:.0f}")
    for p in plates:
        yl, yr = p.edge.y_range
        ax.plot([p.x, p.x], [yl, yr], color="tab:red", lw=1.5)
        ax.annotate(f"{p.id}\n{p.x:+.0f}", (p.x, yr), textcoords="offset points", xytext=(0, 4),
                    ha="center", fontsize=6)
    ax.axvline(0.0, color="k", lw=0.6, ls=":")
    ax.text(0.0, ax.get_ylim()[0], " TP", fontsize=7, va="bottom")
    ax.set_xlabel("x from TP [mm]  (facing direction of travel →)")
    ax.set_ylabel("y [mm]")
    _title(ax, "Plan: templates (red) on the bar over the crossing running edges", 9)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)


def _profile(ax, plate, outline, crossing, device):
    o = np.vstack([outline, outline[:1]])
    ax.fill(o[:, 0], o[:, 1], color="0.85", lw=0)
    ax.plot(o[:, 0], o[:, 1], color="tab:red", lw=0.7)
    s = crossing.section(plate.x, max_step=0.5)
    ax.plot(s.surface[:, 0], s.surface[:, 1], color="k", lw=0.6)
    for a, b in plate.edge.bands:
        ax.plot([a, b], [plate.edge.z_min - 6] * 2, color="tab:green", lw=2)
    w, h = plate.size
    yl, yr = plate.edge.y_range
    _title(ax, f"{plate.id}  x = {plate.x:+.0f} mm   plate {w:.1f} x {h:.1f} x "
               f"{device.plate_thickness_mm:g}", 7)
    ax.annotate("", (yl, device.datum_height_mm + 6), (yr, device.datum_height_mm + 6),
                arrowprops=dict(arrowstyle="<->", lw=0.5))
    ax.text(0.5 * (yl + yr), device.datum_height_mm + 8, f"{w:.1f}", fontsize=6, ha="center")
    # Dimensions instead of axes (axes ticks cost most of the drawing time): the plate
    # height at its left end, the bar notch position from the gauge line y = 0, the datum.
    zl = float(o[0, 1])
    ax.annotate("", (yl - 6, zl), (yl - 6, device.datum_height_mm), arrowprops=dict(arrowstyle="<->", lw=0.5))
    ax.text(yl - 8, 0.5 * (zl + device.datum_height_mm), f"{device.datum_height_mm - zl:.1f}",
            fontsize=6, ha="right", va="center", rotation=90)
    ax.plot([0, 0], [device.datum_height_mm - 8, device.datum_height_mm + 2], color="tab:blue", lw=0.6)
    ax.text(0, device.datum_height_mm + 2, "y=0", fontsize=5, ha="center", va="bottom", color="tab:blue")
    ax.text(device.bar_y_mm, device.datum_height_mm - device.bar_height_mm / 2 - 3,
            f"bar at y={device.bar_y_mm:g}", fontsize=5, ha="center", va="top")
    ax.plot([yr - 50, yr], [s.floor_z - 5] * 2, color="k", lw=1.5)
    ax.text(yr - 25, s.floor_z - 7, "50 mm", fontsize=5, ha="center", va="top")
    ax.set_axis_off()
    ax.set_aspect("equal")
    ax.set_ylim(min(s.floor_z, plate.edge.z_min) - 14, device.datum_height_mm + 16)
    ax.set_xlim(yl - 22, yr + 4)


def write_drawing(crossing, device, plates, outlines, manifest: dict, pdf: Path, png: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(plates)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig = plt.figure(figsize=(16.54, 11.69))  # A3 landscape, inches
    gs = fig.add_gridspec(rows + 2, cols, height_ratios=[2.2, 0.5] + [1.0] * rows, hspace=0.6)
    _plan(fig.add_subplot(gs[0, :]), crossing, device, plates)
    info = fig.add_subplot(gs[1, :])
    info.axis("off")
    info.text(0, 0.9,
              f"crossgauge measuring device  |  design {manifest['design']['name']} "
              f"(hash {manifest['design']['hash']})  |  device {device.name}  |  "
              f"{n} templates, pitch {np.diff(device.stations).mean():.1f} mm  |  "
              f"plates {device.plate_thickness_mm:g} mm {device.material}  |  kerf "
              f"{device.kerf_mm:g} mm\ndatum {device.datum_height_mm:g} mm above the running "
              f"surface  |  all dimensions mm", fontsize=8, va="top")
    info.text(0, 0.2, "Green bars: measured band (the edge follows the design exactly). "
              "Elsewhere the plate bridges at the flangeway clearance above the crossing. "
              "Measuring face = plate face towards +x at the station.", fontsize=8, va="top")
    for i, (p, o) in enumerate(zip(plates, outlines)):
        _profile(fig.add_subplot(gs[2 + i // cols, i % cols]), p, o, crossing, device)
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf", metadata={"CreationDate": None, "Creator": "crossgauge",
                                             "Producer": "crossgauge"})
    atomic_write_bytes(pdf, buf.getvalue())
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    atomic_write_bytes(png, buf.getvalue())
    plt.close(fig)
