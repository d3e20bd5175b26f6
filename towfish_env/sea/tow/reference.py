"""Independent references for the tow chain.

* :func:`continuous_shape`: the calm towing shape of the continuous elastic cables with drag in the
  uniform flow, integrated along the unstretched arc length with SciPy (DOP853) from the fish's
  nose (pulled forward by F̄) through the depressor's point load to the stern. A second derivation:
  a continuous ODE, not the discrete nodes' balance of :func:`towfish_env.sea.tow.chain.static_march`.
* :class:`MoorDynTow`: the same lines, depressor and ends built in MoorDyn (v2, C core with Python
  bindings) from a generated input file: coupled stern and nose points, a free depressor point, a
  uniform current of −V̄ (the frame moving with the ship); its free nodes read and written in the
  chain's layout. TowFishWaves-v2's ``cable="moordyn"`` steps the fish on it
  (:mod:`towfish_env.envs.towfish_waves_v2`).
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import tempfile
import weakref
from contextlib import contextmanager
from pathlib import Path

import numpy as np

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
    from scipy.integrate import solve_ivp  # here: the env imports this module for MoorDynTow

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


def check_moordyn_rig(rig: TowRig) -> None:
    """Refuse (ValueError naming the field) a rig MoorDyn cannot be given: it splits the secondary cable
    at each float, so two floats on one chain node would leave a line of no segments, on which MoorDyn
    aborts the whole process."""
    ks = [k for k, _ in chain.float_nodes(rig)]
    if len(set(ks)) != len(ks):
        l0 = min(rig.secondary.segment_lengths())
        pos = sorted(f.position for f in rig.floats)
        raise ValueError(
            f"rig.floats: positions {pos} m put two floats on one node of the secondary cable's segments; "
            f"MoorDyn needs one float per node: space them more than a segment (>= {l0:g} m) apart or use more "
            "secondary.segments"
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
    check_moordyn_rig(rig)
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


DTM = 5e-4
"""MoorDyn's own RK4 step dtM (s): the step of the agreement in docs/waves.md."""


class MoorDynError(RuntimeError):
    """MoorDyn refused a step or returned a non-finite force, or its state is not laid out as read here."""


@contextmanager
def _quiet():
    """The process's stdout and stderr (file descriptors 1 and 2) sent to the null device: MoorDyn's
    Create prints its banner and the entities it loaded before a verbosity can be set."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


class MoorDynTow:
    """The rig in MoorDyn at tow speed V̄, ends at the static shape of the fish frame.

    ``stern``, ``nose``: mean positions (fish frame); ``guesses``: MoorDyn's starting points for the
    free points (depressor, floats) by chain node index. ``initial_conditions``: run MoorDyn's own
    initial-condition solver in Init (False: skip it, for a state set by :meth:`set_free_nodes`).
    :meth:`settle` lets the lines come to rest with both ends held; :meth:`step` advances them
    with the ends moved. The free nodes' states are read and written in the chain's order and
    layout (x, z, ẋ, ż of nodes 1..S−1, :mod:`towfish_env.sea.tow.system`'s tow block), through
    MoorDyn's serialized state (MoorDyn 2.7's layout, checked on construction)."""

    def __init__(self, rig: TowRig, vbar: float, stern, nose, guesses: dict, dtm: float = DTM,
                 initial_conditions: bool = True) -> None:  # fmt: skip
        import moordyn

        self.moordyn = moordyn
        self.system = None
        self._dir = tempfile.TemporaryDirectory(prefix="towfish_moordyn_")
        try:
            self._build(rig, vbar, stern, nose, guesses, dtm, initial_conditions)
        except BaseException:
            self.close()
            raise
        # an instance dropped without close() still frees MoorDyn and the folder when collected
        self._release = weakref.finalize(self, _release, moordyn, self.system, self._dir)

    def _build(self, rig, vbar, stern, nose, guesses, dtm, initial_conditions) -> None:
        md = self.moordyn
        folder = Path(self._dir.name)
        self.z0 = stern[1] - STERN_DEPTH
        self.vbar = vbar
        self.stern = np.asarray(stern, float)
        self.nose = np.asarray(nose, float)
        path = write_moordyn_input(folder, rig, vbar, stern, nose, guesses, dtm)
        cwd = os.getcwd()
        os.chdir(folder)  # MoorDyn reads the current profile and tables beside the input file
        try:
            with _quiet():
                self.system = md.Create(str(path))
            md.SetVerbosity(self.system, md.LEVEL_NONE)  # failures are reported through MoorDynError
            init = md.Init if initial_conditions else md.Init_NoIC
            if init(self.system, self._coupled(self.stern, self.nose), [0.0] * 6) != md.ERRCODE_SUCCESS:
                raise MoorDynError("MoorDyn's Init failed for this rig")
        finally:
            os.chdir(cwd)
        self.t = 0.0
        self.lines = [md.GetLine(self.system, i + 1) for i in range(md.GetNumberLines(self.system))]
        self.points = [md.GetPoint(self.system, i + 1) for i in range(md.GetNumberPoints(self.system))]
        self.depressor = self.points[1]
        dep = rig.primary.segments
        n_seg = dep + rig.secondary.segments
        joints = free_point_nodes(rig)
        self.point_nodes = [0, dep, *(k for k in joints if k != dep), n_seg]
        """Chain node of each MoorDyn point, in MoorDyn's order (stern, depressor, the other free points, nose)."""
        self.cuts = [0, *joints, n_seg]
        """Line j of MoorDyn runs from chain node cuts[j] to cuts[j + 1]."""
        self.n_primary_lines = 1 + sum(1 for k in joints if k < dep)
        self._starts = self._layout(np.frombuffer(md.Serialize(self.system), dtype=np.uint64))

    def _layout(self, words: np.ndarray) -> list[int]:
        """Word offsets, in the serialized state, of each point's (x, y, z, ẋ, ẏ, ż) and of each line's
        (N − 1) × 6 interior node states (the time integrator's current state comes after the count
        of waves-time words and the time)."""
        md = self.moordyn
        shapes = [(1, 6)] * len(self.points) + [(md.GetLineN(line) - 1, 6) for line in self.lines]
        i = 2
        if int(words[i]) != len(shapes):
            raise MoorDynError(f"MoorDyn's serialized state holds {int(words[i])} entities, expected {len(shapes)}")
        i += 1
        starts = []
        for rows, cols in shapes:
            if (int(words[i]), int(words[i + 1])) != (rows, cols):
                raise MoorDynError(f"MoorDyn's serialized state is not laid out as MoorDyn 2.7's (at word {i})")
            starts.append(i + 2)
            i += 2 + rows * cols
        first = np.array(md.GetLineNodePos(self.lines[0], 1))
        if not np.allclose(words[starts[len(self.points)] : starts[len(self.points)] + 3].view(np.float64), first):
            raise MoorDynError("MoorDyn's serialized state does not hold the primary line's node positions")
        return starts

    def _coupled(self, stern, nose):
        return [stern[0], 0.0, -(stern[1] - self.z0), nose[0], 0.0, -(nose[1] - self.z0)]

    def _vel(self, vs, vn):
        return [vs[0], 0.0, -vs[1], vn[0], 0.0, -vn[1]]

    def _rows(self):
        """(word offset, chain node) of each free node's state row."""
        n_pts = len(self.points)
        for j in range(1, n_pts - 1):
            yield self._starts[j], self.point_nodes[j]
        for j, start in enumerate(self._starts[n_pts:]):
            for i in range(self.cuts[j + 1] - self.cuts[j] - 1):
                yield start + 6 * i, self.cuts[j] + 1 + i

    def save(self) -> bytes:
        """MoorDyn's whole state (restored by :meth:`load`)."""
        return self.moordyn.Serialize(self.system)

    def load(self, state: bytes, t: float | None = None) -> None:
        """Restore a state of :meth:`save` (and the clock: ``t``, or the saved one)."""
        self.moordyn.Deserialize(self.system, state)
        self.t = float(np.frombuffer(state, dtype=np.float64, count=2)[1]) if t is None else t

    def free_nodes(self, state: bytes | None = None) -> np.ndarray:
        """(S − 1, 4): x, z, ẋ, ż (fish frame) of chain nodes 1..S−1 in ``state`` (default: now)."""
        f = np.frombuffer(self.save() if state is None else state, dtype=np.float64)
        out = np.empty((self.cuts[-1] - 1, 4))
        for a, k in self._rows():
            out[k - 1] = (f[a], self.z0 - f[a + 2], f[a + 3], -f[a + 5])
        return out

    def set_free_nodes(self, nodes: np.ndarray, t: float = 0.0) -> None:
        """Put chain nodes 1..S−1 at ``nodes`` ((S − 1, 4): x, z, ẋ, ż, fish frame), the clock at ``t``."""
        f = np.frombuffer(self.save(), dtype=np.float64).copy()
        f[1] = t
        for a, k in self._rows():
            x, z, vx, vz = nodes[k - 1]
            f[a : a + 6] = (x, 0.0, self.z0 - z, vx, 0.0, -vz)
        self.load(f.tobytes(), t)

    def step(self, stern, stern_v, nose, nose_v, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance dt with the ends' positions and velocities at the step's start (fish frame; MoorDyn
        moves them at those velocities through the step); returns the lines' forces on (stern, nose)
        in the fish frame at the step's end. MoorDynError if MoorDyn fails or a force is not finite."""
        try:
            f = self.moordyn.Step(self.system, self._coupled(stern, nose), self._vel(stern_v, nose_v), self.t, dt)
        except RuntimeError as err:
            raise MoorDynError(f"MoorDyn step at t = {self.t:.4g} s failed: {err}") from err
        if not all(math.isfinite(v) for v in f):
            raise MoorDynError(f"MoorDyn step at t = {self.t:.4g} s returned a non-finite force {f}")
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
        """Tension (with the internal damping) of the secondary cable's last segment at the nose (N)."""
        last = self.lines[-1]
        n = self.moordyn.GetLineN(last)
        return float(np.linalg.norm(self.moordyn.GetLineNodeTen(last, n)))

    def stern_tension(self) -> float:
        """Tension (with the internal damping) of the primary cable's first segment at the stern (N)."""
        return float(np.linalg.norm(self.moordyn.GetLineNodeTen(self.lines[0], 0)))

    def nose_stretch(self) -> float:
        """Length of the last segment over its unstretched length, minus 1 (≤ 0: slack)."""
        last = self.lines[-1]
        n = self.moordyn.GetLineN(last)
        a = np.array(self.moordyn.GetLineNodePos(last, n - 1))
        b = np.array(self.moordyn.GetLineNodePos(last, n))
        return float(np.linalg.norm(b - a) / (self.moordyn.GetLineUnstretchedLength(last) / n) - 1.0)

    def depressor_position(self) -> np.ndarray:
        """Depressor (x, z) in the fish frame."""
        pos = self.moordyn.GetPointPos(self.depressor)
        return np.array([pos[0], self.z0 - pos[2]])

    def close(self) -> None:
        """Free MoorDyn's system and the temporary folder (idempotent)."""
        release = getattr(self, "_release", None)
        if release is not None:
            release()
        elif self.system is not None:  # a failed construction
            self.moordyn.Close(self.system)
        self.system = None
        self._dir.cleanup()


def _release(moordyn, system, folder: tempfile.TemporaryDirectory) -> None:
    moordyn.Close(system)
    folder.cleanup()
