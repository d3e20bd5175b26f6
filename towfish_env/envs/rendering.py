"""The tow-fish drawn for ``render_mode="rgb_array"`` (matplotlib, Agg backend): the side view of every env,
and the top view TowFish3D-v0 adds beside it."""

from __future__ import annotations

import math

import numpy as np

from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

FRAME_SIZE = (480, 320)


def draw_towfish(fig, params: TowFishParams, state: np.ndarray, delta: float, speed: float, limits: ActuatorLimits):
    """Draw the fish (pitch, depth, fin, mass, cable) and return ``(fig, uint8 RGB frame)``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

    if fig is None:
        fig = Figure(figsize=(FRAME_SIZE[0] / 80, FRAME_SIZE[1] / 80), dpi=80)
        FigureCanvasAgg(fig)
    fig.clear()
    ax = fig.add_axes([0.0, 0.0, 1.0, 1.0])
    b3, theta, r1 = float(state[0]), float(state[1]), float(state[5])
    half_l, radius = params.length / 2, params.diameter / 2
    # Screen coordinates: x forward, y up; depth error drawn to scale about the nominal line.
    axis = np.array([math.cos(theta), math.sin(theta)])
    normal_down = np.array([math.sin(theta), -math.cos(theta)])
    centre = np.array([0.0, -b3])
    ax.axhline(0.0, color="0.8", lw=1, ls="--")
    ax.add_patch(Ellipse(centre, 2 * half_l, 2 * radius, angle=math.degrees(theta), fc="#f4b942", ec="k"))
    nose = centre + half_l * axis
    depressor_dir = np.array([1.0, -math.atan2(b3 - half_l * math.sin(theta), params.cable_length)])
    cable_end = nose + 1.5 * depressor_dir / np.linalg.norm(depressor_dir)
    ax.plot([nose[0], cable_end[0]], [nose[1], cable_end[1]], color="k", lw=1.5)
    tail = centre - half_l * axis
    fin_angle = theta + delta  # positive δS: trailing edge down, tail lift up, nose-down moment
    fin_tip = tail - 0.35 * np.array([math.cos(fin_angle), math.sin(fin_angle)])
    ax.plot([tail[0], fin_tip[0]], [tail[1], fin_tip[1]], color="#1f4e79", lw=4)
    rail = limits.rail_max if limits.rail_max is not None else 0.25
    mass_pos = centre + r1 * axis + params.gamma * normal_down
    rail_a = centre - rail * axis + params.gamma * normal_down
    rail_b = centre + rail * axis + params.gamma * normal_down
    ax.plot([rail_a[0], rail_b[0]], [rail_a[1], rail_b[1]], color="0.3", lw=2)
    ax.plot(*mass_pos, "o", color="#b22222", ms=9)
    ax.text(
        0.02,
        0.97,
        f"V={speed:.2f} m/s  θ={math.degrees(theta):+.1f}°  b3={b3:+.2f} m\n"
        f"δS={math.degrees(delta):+.1f}°  r1={r1:+.3f} m",
        fontsize=9,
        va="top",
        family="monospace",
        transform=ax.transAxes,
    )
    ax.set_xlim(-2.0, 2.0)  # 4 m wide, the frame's 3:2 aspect keeps metres square
    ax.set_ylim(-b3 - 4.0 / 3.0, -b3 + 4.0 / 3.0)
    ax.axis("off")
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    return fig, frame


def draw_top_view(fig, params: TowFish3DParams, limits: TowFish3DLimits, x: np.ndarray, delta_r: float, current: float):
    """The fish seen from above (x forward to the right, starboard down the screen), drawn to scale about the
    depressor's track: hull at heading ψ and lateral offset y, the rudder at δR (+: trailing edge to starboard,
    nose turning to starboard), the lateral rail and its mass at (r_x, r_y), the cable toward the depressor,
    the cross-current as an arrow. Returns ``(fig, uint8 RGB frame)`` of :data:`FRAME_SIZE`."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

    if fig is None:
        fig = Figure(figsize=(FRAME_SIZE[0] / 80, FRAME_SIZE[1] / 80), dpi=80)
        FigureCanvasAgg(fig)
    fig.clear()
    ax = fig.add_axes([0.0, 0.0, 1.0, 1.0])
    lon = params.longitudinal
    y, psi, phi = float(x[7]), float(x[9]), float(x[8])
    rx, ry = float(x[5]), float(x[13])
    half_l, radius = lon.length / 2, lon.diameter / 2
    axis = np.array([math.cos(psi), -math.sin(psi)])  # screen: starboard (+y) is down
    side = np.array([-math.sin(psi), -math.cos(psi)])  # the body's starboard axis on the screen
    centre = np.array([0.0, -y])
    ax.axhline(0.0, color="0.8", lw=1, ls="--")  # the depressor's track
    ax.add_patch(Ellipse(centre, 2 * half_l, 2 * radius, angle=-math.degrees(psi), fc="#f4b942", ec="k"))
    nose = centre + half_l * axis
    to_depressor = np.array([lon.cable_length, y + half_l * math.sin(psi)])
    cable_end = nose + 1.5 * to_depressor / np.linalg.norm(to_depressor)
    ax.plot([nose[0], cable_end[0]], [nose[1], cable_end[1]], color="k", lw=1.5)
    tail = centre - half_l * axis
    trailing = -axis * math.cos(delta_r) + side * math.sin(delta_r)  # +δR: trailing edge to starboard
    fin_tip = tail + 0.35 * trailing
    ax.plot([tail[0], fin_tip[0]], [tail[1], fin_tip[1]], color="#1f4e79", lw=4)
    rail = limits.lateral_rail_max
    rail_a, rail_b = centre + rx * axis - rail * side, centre + rx * axis + rail * side
    ax.plot([rail_a[0], rail_b[0]], [rail_a[1], rail_b[1]], color="0.3", lw=2)
    ax.plot(*(centre + rx * axis + ry * side), "o", color="#b22222", ms=9)
    if current:  # the cross-current, + starboard: down the screen, 0.1 of the frame's height per m/s
        ax.annotate("", xy=(0.95, 0.8 - 0.1 * current), xytext=(0.95, 0.8), xycoords="axes fraction",
                    arrowprops={"arrowstyle": "->", "color": "#1f77b4", "lw": 2})  # fmt: skip
    ax.text(
        0.02, 0.97,
        f"top  y={y:+.2f} m  ψ={math.degrees(psi):+.1f}°  φ={math.degrees(phi):+.1f}°\n"
        f"δR={math.degrees(delta_r):+.1f}°  r_y={ry:+.3f} m  v_c={current:+.2f} m/s",
        fontsize=9, va="top", family="monospace", transform=ax.transAxes,
    )  # fmt: skip
    ax.set_xlim(-2.0, 2.0)
    ax.set_ylim(-y - 4.0 / 3.0, -y + 4.0 / 3.0)
    ax.axis("off")
    fig.canvas.draw()
    return fig, np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
