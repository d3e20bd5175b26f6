"""Independent references for the tow chain.

* :func:`continuous_shape`: the calm towing shape of the continuous elastic cables with drag in the
  uniform flow, integrated along the unstretched arc length with SciPy (DOP853) from the fish's
  nose (pulled forward by F̄) through the depressor's point load to the stern. A second derivation:
  a continuous ODE, not the discrete nodes' balance of :func:`towfish_env.sea.tow.chain.static_march`.
* :class:`MoorDynTow`: the same lines, depressor and ends built in MoorDyn (v2, C core with Python
  bindings) from a generated input file: coupled stern and nose points, a free depressor point, a
  uniform current of −V̄ (the frame moving with the ship), and optionally TowFish-v1's fish in the
  loop (its nose force from MoorDyn's coupled point, held over each coupling step).
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from towfish_env.physics import dynamics
from towfish_env.sea.tow import chain
from towfish_env.sea.tow.rig import RHO, Line, TowRig


def _drag_per_length(line: Line, ux: float, uz: float, vbar: float) -> tuple[float, float]:
    """Drag per unstretched length on a cable at rest with unit tangent u in the flow (−V̄, 0)."""
    wx, wz = -vbar, 0.0
    wt = wx * ux + wz * uz
    wnx, wnz = wx - wt * ux, wz - wt * uz
    wn = math.hypot(wnx, wnz)
    kn = 0.5 * RHO * line.diameter * line.normal_drag_coefficient * wn
    kt = 0.5 * RHO * math.pi * line.diameter * line.tangential_drag_coefficient * abs(wt)
    return kn * wnx + kt * wt * ux, kn * wnz + kt * wt * uz


def _strain(line: Line, t: float) -> float:
    if t <= line.knee_tension:
        return t / line.soft_stiffness
    return line.knee_strain + (t - line.knee_tension) / line.axial_stiffness


def continuous_shape(rig: TowRig, vbar: float, fbar: float, nose: tuple[float, float], points: int = 201) -> dict:
    """Positions along both cables of the continuous model: {"secondary": (s, x, z), "primary": (s, x, z),
    "depressor": (x, z), "stern": (x, z), "stern_tension": T}. Floats are not modelled here."""
    if rig.floats:
        raise ValueError("continuous_shape: floats are not modelled; use a rig without floats")

    def ode(line):
        def f(_s, y):
            _x, _z, fx, fz = y
            t = math.hypot(fx, fz)
            ux, uz = fx / t, fz / t
            stretch = 1.0 + _strain(line, t)
            dx, dz = _drag_per_length(line, ux, uz, vbar)
            return [-stretch * ux, -stretch * uz, dx, dz + line.weight_per_length]

        return f

    out = {}
    y0 = [nose[0], nose[1], -fbar, 0.0]
    for name, line in (("secondary", rig.secondary), ("primary", rig.primary)):
        s = np.linspace(0.0, line.length, points)
        sol = solve_ivp(ode(line), (0.0, line.length), y0, method="DOP853", rtol=1e-11, atol=1e-11, t_eval=s)
        out[name] = (s, sol.y[0], sol.y[1])
        end = sol.y[:, -1]
        if name == "secondary":
            out["depressor"] = (end[0], end[1])
            d = rig.depressor
            y0 = [end[0], end[1], end[2] - 0.5 * RHO * d.drag_area * vbar * vbar, end[3] + d.weight]
        else:
            out["stern"] = (end[0], end[1])
            out["stern_tension"] = math.hypot(end[2], end[3])
    return out


# ---- MoorDyn ------------------------------------------------------------------------------------

STERN_DEPTH = 10.0
"""Depth (m) at which the stern point sits in the MoorDyn model: MoorDyn sets the current to zero
above the surface, and the stern heaves by metres."""


def _line_type(name: str, line: Line, folder: Path, segment_length: float | None = None) -> str:
    ba = line.damping_ba(segment_length)
    if line.low_load_stiffness is None or line.low_load_stiffness == line.axial_stiffness:
        ea = f"{line.axial_stiffness:.12g}"
    else:  # the bilinear curve as MoorDyn's strain-tension lookup table
        ek = line.knee_strain
        top = 1.0
        table = [(0.0, 0.0), (ek, line.knee_tension), (top, line.knee_tension + line.axial_stiffness * (top - ek))]
        fname = f"{name}_ea.txt"
        with open(folder / fname, "w") as fh:
            rows = "\n".join(f"{a:.12g} {b:.12g}" for a, b in table)
            fh.write(
                f"---- {name} ----\nStrain Tension\n(-) (N)\n{rows}"
            )  # no trailing newline: MoorDyn reads it as a point
        ea = fname
    return (
        f"{name} {line.diameter:.12g} {line.mass_per_length:.12g} {ea} {ba:.12g} 0 "
        f"{line.normal_drag_coefficient:.12g} {line.normal_added_mass_coefficient:.12g} "
        f"{line.tangential_drag_coefficient:.12g} {line.tangential_added_mass_coefficient:.12g}"
    )


def free_point_nodes(rig: TowRig) -> list[int]:
    """Chain nodes that are MoorDyn free points: the depressor, the joints of a graded line's sections
    and the floats, in node order."""
    cuts = {rig.primary.segments}
    j = 0
    for line in (rig.primary, rig.secondary):
        for _length, n in line.section_list()[:-1]:
            cuts.add(j + n)
            j += n
        j += line.section_list()[-1][1]
    cuts.update(k for k, _ in chain.float_nodes(rig))
    return sorted(cuts)


def _segment_types(rig: TowRig) -> list[tuple[str, Line, float | None]]:
    """Per chain segment: (MoorDyn line type name, line, segment length for BA or None: uniform)."""
    out = []
    for name, line in (("primary", rig.primary), ("secondary", rig.secondary)):
        for k, (length, n) in enumerate(line.section_list()):
            if line.sections:
                out += [(f"{name}{k + 1}", line, length / n)] * n
            else:
                out += [(name, line, None)] * n
    return out


def write_moordyn_input(
    folder: Path, rig: TowRig, vbar: float, stern: tuple[float, float], nose: tuple[float, float],
    guesses: dict, dtm: float, scheme: str = "RK4",
) -> Path:  # fmt: skip
    """The MoorDyn input file (and its current profile and stiffness tables) for ``rig`` at V̄ in
    ``folder``; positions in the fish frame (x fwd, z down), converted to MoorDyn's z up with the
    stern at −STERN_DEPTH. ``guesses``: starting positions of the free points by chain node index
    (:func:`free_point_nodes`: the depressor, the joints of graded lines' sections, the floats).
    Floats and section joints split a cable into lines joined at free points (MoorDyn's way of
    clamping a float on a line; a joint is a point without mass, volume or drag)."""
    z0 = stern[1] - STERN_DEPTH

    def zmd(z):
        return -(z - z0)

    depth = 50.0 + zmd(nose[1]) * -1.0 + STERN_DEPTH + 500.0
    with open(folder / "current_profile.txt", "w") as fh:
        fh.write(
            "--- uniform current: the water in the frame moving with the ship ---\nz ux uy uz\n(m) (m/s) (m/s) (m/s)\n"
        )
        fh.write(f"{-depth:.6g} {-vbar:.12g} 0 0\n0.0 {-vbar:.12g} 0 0\n")
    d = rig.depressor
    dep = rig.primary.segments
    n_seg = dep + rig.secondary.segments
    floats = dict(chain.float_nodes(rig))
    points = [f"1 Coupled {stern[0]:.12g} 0 {zmd(stern[1]):.12g} 0 0 0 0"]
    g = guesses[dep]
    points.append(f"2 Free {g[0]:.12g} 0 {zmd(g[1]):.12g} {d.mass:.12g} {d.volume:.12g} {d.drag_area:.12g} "
                  f"{d.added_mass_coefficient:.12g}")  # fmt: skip
    cuts = free_point_nodes(rig)
    ids = {0: 1, dep: 2}
    for k in cuts:
        if k == dep:
            continue
        g = guesses[k]
        if k in floats:
            f = floats[k]
            mass = RHO * f.volume - f.buoyancy / 9.81
            points.append(f"{len(points) + 1} Free {g[0]:.12g} 0 {zmd(g[1]):.12g} {mass:.12g} {f.volume:.12g} "
                          f"{f.drag_area:.12g} 0.5")  # fmt: skip
        else:
            points.append(f"{len(points) + 1} Free {g[0]:.12g} 0 {zmd(g[1]):.12g} 0 0 0 0")
        ids[k] = len(points)
    points.append(f"{len(points) + 1} Coupled {nose[0]:.12g} 0 {zmd(nose[1]):.12g} 0 0 0 0")
    ids[n_seg] = len(points)
    types = _segment_types(rig)
    l0 = [length for line in (rig.primary, rig.secondary) for length in line.segment_lengths()]
    bounds = [0, *cuts, n_seg]
    lines = []
    for a, b in itertools.pairwise(bounds):
        name = types[a][0]
        if not (rig.primary.sections or rig.secondary.sections) and name == "secondary":
            length = (b - a) * (rig.secondary.length / rig.secondary.segments)
        else:
            length = sum(l0[a:b])
        lines.append(f"{len(lines) + 1} {name} {ids[a]} {ids[b]} {length:.12g} {b - a} -")
    names = dict.fromkeys((t[0], t[1], t[2]) for t in types)
    line_types = "\n".join(_line_type(name, line, folder, seg) for name, line, seg in names)
    nl = "\n"
    text = f"""MoorDyn input: two-stage tow (towfish_env.sea.tow.reference)
---------------------- LINE TYPES -----------------------------------
TypeName Diam Mass/m EA BA EI Cd Ca CdAx CaAx
(name) (m) (kg/m) (N) (N-s) (N-m^2) (-) (-) (-) (-)
{line_types}
---------------------- POINTS ---------------------------------------
ID Attachment X Y Z Mass Volume CdA Ca
(#) (word/ID) (m) (m) (m) (kg) (m^3) (m^2) (-)
{nl.join(points)}
---------------------- LINES ----------------------------------------
ID LineType AttachA AttachB UnstrLen NumSegs LineOutputs
(#) (name) (ID) (ID) (m) (-) (-)
{nl.join(lines)}
---------------------- OPTIONS -----------------------------------------
{dtm:.12g} dtM
{scheme} tScheme
{RHO:.12g} rho
9.81 g
{depth:.6g} WtrDpth
1 Currents
1.0 CdScaleIC
1.0 dtIC
5 TmaxIC
0 writeLog
1 disableOutput
1 disableOutTime
------------------------- need this line -------------------------------------
"""
    path = folder / "tow.txt"
    path.write_text(text)
    return path


@njit(cache=True)
def _fish_steps(x, xi, vbar, fx, fz, p, h, n, out):
    """n RK4 steps of TowFish-v1's fish (fins and mass at rest) with the world force (fx, fz) at the
    nose held; ξ integrated alongside. Returns ξ."""
    k1 = np.empty(7)
    k2 = np.empty(7)
    k3 = np.empty(7)
    k4 = np.empty(7)
    xt = np.empty(7)
    for _ in range(n):
        q = np.empty(4)
        for stage in range(4):
            src = x
            if stage == 1:
                for i in range(7):
                    xt[i] = x[i] + 0.5 * h * k1[i]
                src = xt
            elif stage == 2:
                for i in range(7):
                    xt[i] = x[i] + 0.5 * h * k2[i]
                src = xt
            elif stage == 3:
                for i in range(7):
                    xt[i] = x[i] + h * k3[i]
                src = xt
            kk = k1 if stage == 0 else (k2 if stage == 1 else (k3 if stage == 2 else k4))
            ct = math.cos(src[1])
            st = math.sin(src[1])
            f1 = fx * ct - fz * st
            f3 = fx * st + fz * ct
            dynamics._rhs_towed(src, vbar, 0.0, 0.0, p, kk, True, f1, f3, -0.5 * p[dynamics.P_L] * f3)
            q[stage] = (vbar + src[3]) * ct + src[4] * st - vbar
        for i in range(7):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        xi += h / 6.0 * (q[0] + 2.0 * q[1] + 2.0 * q[2] + q[3])
        dynamics._apply_rail_stop(x, p)
    return xi


class MoorDynTow:
    """The rig in MoorDyn at tow speed V̄, ends at the static shape of the fish frame.

    ``stern``, ``nose``: mean positions (fish frame); ``guesses``: MoorDyn's starting points for the
    free points (depressor, floats) by chain node index. :meth:`settle` lets the lines come to rest with both ends held;
    :meth:`run` steps it with a moving stern and optionally the passive fish in the loop."""

    def __init__(self, rig: TowRig, vbar: float, stern, nose, guesses: dict, dtm: float = 5e-4) -> None:
        import moordyn

        self.moordyn = moordyn
        self._dir = tempfile.TemporaryDirectory(prefix="towfish_moordyn_")
        folder = Path(self._dir.name)
        self.z0 = stern[1] - STERN_DEPTH
        self.vbar = vbar
        self.stern = np.asarray(stern, float)
        self.nose = np.asarray(nose, float)
        path = write_moordyn_input(folder, rig, vbar, stern, nose, guesses, dtm)
        cwd = os.getcwd()
        os.chdir(folder)  # MoorDyn reads the current profile and tables beside the input file
        try:
            self.system = moordyn.Create(str(path))
            moordyn.SetVerbosity(self.system, moordyn.LEVEL_ERR) if hasattr(moordyn, "SetVerbosity") else None
            moordyn.Init(self.system, self._coupled(self.stern, self.nose), [0.0] * 6)
        finally:
            os.chdir(cwd)
        self.t = 0.0
        self.lines = [moordyn.GetLine(self.system, i + 1) for i in range(moordyn.GetNumberLines(self.system))]
        self.n_primary_lines = 1 + sum(1 for k in free_point_nodes(rig) if k < rig.primary.segments)
        self.depressor = moordyn.GetPoint(self.system, 2)

    def _coupled(self, stern, nose):
        return [stern[0], 0.0, -(stern[1] - self.z0), nose[0], 0.0, -(nose[1] - self.z0)]

    def _vel(self, vs, vn):
        return [vs[0], 0.0, -vs[1], vn[0], 0.0, -vn[1]]

    def step(self, stern, stern_v, nose, nose_v, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance dt with the ends' positions and velocities at the step's start (fish frame);
        returns the lines' forces on (stern, nose) in the fish frame."""
        f = self.moordyn.Step(self.system, self._coupled(stern, nose), self._vel(stern_v, nose_v), self.t, dt)
        self.t += dt
        return np.array([f[0], -f[2]]), np.array([f[3], -f[5]])

    def settle(self, seconds: float, dt: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Hold both ends for ``seconds``; returns the last end forces."""
        z = np.zeros(2)
        out = (z, z)
        for _ in range(round(seconds / dt)):
            out = self.step(self.stern, z, self.nose, z, dt)
        return out

    def node_positions(self) -> list[np.ndarray]:
        """(N+1, 2) node positions of the primary and of the whole secondary cable (fish frame)."""
        res = []
        for line in self.lines:
            n = self.moordyn.GetLineN(line)
            pts = np.array([self.moordyn.GetLineNodePos(line, i) for i in range(n + 1)])
            res.append(np.column_stack([pts[:, 0], self.z0 - pts[:, 2]]))
        k = self.n_primary_lines
        return [
            np.concatenate([res[0]] + [r[1:] for r in res[1:k]]),
            np.concatenate([res[k]] + [r[1:] for r in res[k + 1 :]]),
        ]

    def nose_tension(self) -> float:
        """Tension of the secondary cable's last segment at the nose (N)."""
        last = self.lines[-1]
        n = self.moordyn.GetLineN(last)
        return float(np.linalg.norm(self.moordyn.GetLineNodeTen(last, n)))

    def depressor_position(self) -> np.ndarray:
        """Depressor (x, z) in the fish frame."""
        pos = self.moordyn.GetPointPos(self.depressor)
        return np.array([pos[0], self.z0 - pos[2]])

    def close(self) -> None:
        """Free MoorDyn's system and the temporary folder."""
        if self.system is not None:
            self.moordyn.Close(self.system)
            self.system = None
        self._dir.cleanup()

    def run_fish(self, fish_x: np.ndarray, xi: float, p: np.ndarray, stern_motion, seconds: float,
                 coupling_dt: float = 0.01, fish_sub: int = 2, record_dt: float = 0.1) -> dict:  # fmt: skip
        """Passive TowFish-v1 fish on the MoorDyn lines, the stern moved by ``stern_motion(t) ->
        (dz, dvz)`` (heave only, m down). Records every ``record_dt``: nose tension, depressor z,
        fish pitch and depth."""
        x = np.array(fish_x, dtype=float)
        half_l = 0.5 * p[dynamics.P_L]
        n_rec = round(record_dt / coupling_dt)
        rec = {"t": [], "tension": [], "slack": [], "depressor_z": [], "theta": [], "depth": []}
        n_steps = round(seconds / coupling_dt)
        vbar = self.vbar
        for k in range(n_steps):
            t = k * coupling_dt
            dz, dvz = stern_motion(t)
            ct, st = math.cos(x[1]), math.sin(x[1])
            v1 = vbar + x[3]
            v3n = x[4] - half_l * x[2]
            nose = (xi + half_l * ct, x[0] - half_l * st)
            nose_v = (v1 * ct + v3n * st - vbar, -v1 * st + v3n * ct)
            stern = self.stern + np.array([0.0, dz])  # heave only, as the env
            _, fn = self.step(stern, (0.0, dvz), nose, nose_v, coupling_dt)
            xi = _fish_steps(x, xi, vbar, fn[0], fn[1], p, coupling_dt / fish_sub, fish_sub, x)
            if (k + 1) % n_rec == 0:
                rec["t"].append(t + coupling_dt)
                rec["tension"].append(float(np.hypot(*fn)))  # the load on the fish, as the env's tension_N
                rec["slack"].append(self.nose_tension() <= 0.0)
                rec["depressor_z"].append(self.depressor_position()[1])
                rec["theta"].append(x[1])
                rec["depth"].append(x[0])
        return {k: np.asarray(v) for k, v in rec.items()}
