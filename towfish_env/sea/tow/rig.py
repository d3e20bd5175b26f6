"""The two-stage tow's rig: primary cable, depressor, secondary cable (and floats), with units and sources.

Every number is an input a user would rig; the defaults are estimates with their sources in the
field docstrings. :class:`TowRig` validates on construction: a bad field raises a one-line
ValueError/TypeError naming the field and its allowed range or the fix.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from towfish_env.physics.parameters import check_range

RHO = 1025.0
"""Sea-water density (kg/m³), as TowFishParams."""
GRAVITY = 9.81
MIN_SEGMENTS = 2
MAX_SEGMENTS = 200


@dataclass(frozen=True)
class Line:
    """A cable or rope of uniform properties, lumped into ``segments`` equal segments (MoorDyn's
    discretization: N segments, N + 1 nodes, each node carries half of each adjacent segment)."""

    length: float
    """Unstretched length (m)."""
    segments: int
    """Number of segments N (-)."""
    diameter: float
    """Volume-equivalent diameter d (m): displacement, added mass and drag per length."""
    mass_per_length: float
    """Mass in air per length (kg/m)."""
    axial_stiffness: float
    """EA (N) of the working-load range."""
    low_load_stiffness: float | None = None
    """EA below ``knee_tension`` (N); None: the same as ``axial_stiffness`` (a linear rope)."""
    knee_tension: float = 0.0
    """Tension where the low-load stiffness gives way to EA (N): a bilinear tension-strain curve."""
    damping_ratio: float = 0.5
    """Internal axial damping as MoorDyn's −ζ input: BA = ζ l_seg √(EA m') (N·s), per segment
    c = BA / l_seg (N·s/m). MoorDyn's documentation advises near-critical segment damping."""
    normal_drag_coefficient: float = 1.2
    """C_dn on the frontal area d·l (-): a circular cylinder at subcritical Reynolds number (Hoerner,
    *Fluid-Dynamic Drag*, 1965); an estimate for a rope."""
    tangential_drag_coefficient: float = 0.02
    """C_dt on the wetted area π·d·l (-): the middle of the 0.01-0.03 range of lumped-mass cable
    models (Ablow & Schechter, Ocean Engineering 10, 1983); an estimate."""
    normal_added_mass_coefficient: float = 1.0
    """C_an on the displaced volume (-): 1, a circular cylinder in potential flow (DNV-RP-C205 Table D-2)."""
    tangential_added_mass_coefficient: float = 0.0
    """C_at (-): 0, a slender cylinder moving along its axis displaces no fluid."""
    sections: tuple[tuple[float, int], ...] = ()
    """A graded line: (length (m), segments) of consecutive uniform sections from the line's first
    end (the stern's side) to its last; ``()``: one uniform section of ``segments``. The lengths sum
    to ``length``, the segments to ``segments``; a node joining two sections takes each half on its
    own segment's tangent (MoorDyn's point joining two lines), so a graded line is MoorDyn's lines
    in series."""

    def __post_init__(self) -> None:
        check_range("length", self.length, 0.0, 1e4, open_low=True)
        check_range("segments", self.segments, MIN_SEGMENTS, MAX_SEGMENTS, integer=True)
        self._check_sections()
        check_range("diameter", self.diameter, 0.0, 0.5, open_low=True)
        check_range("mass_per_length", self.mass_per_length, 0.0, 1e3, open_low=True)
        check_range("axial_stiffness", self.axial_stiffness, 0.0, 1e10, open_low=True)
        if self.low_load_stiffness is not None:
            check_range("low_load_stiffness", self.low_load_stiffness, 0.0, self.axial_stiffness, open_low=True)
        check_range("knee_tension", self.knee_tension, 0.0, 1e8)
        check_range("damping_ratio", self.damping_ratio, 0.0, 5.0)
        check_range("normal_drag_coefficient", self.normal_drag_coefficient, 0.0, 3.0)
        check_range("tangential_drag_coefficient", self.tangential_drag_coefficient, 0.0, 0.2)
        check_range("normal_added_mass_coefficient", self.normal_added_mass_coefficient, 0.0, 2.0)
        check_range("tangential_added_mass_coefficient", self.tangential_added_mass_coefficient, 0.0, 2.0)

    def _check_sections(self) -> None:
        if not isinstance(self.sections, tuple):
            raise TypeError(f"sections must be a tuple of (length, segments) pairs, got {type(self.sections).__name__}")
        for k, sec in enumerate(self.sections):
            if not (isinstance(sec, tuple) and len(sec) == 2):
                raise TypeError(f"sections[{k}] must be a (length, segments) pair, got {sec!r}")
            check_range(f"sections[{k}] length", sec[0], 0.0, 1e4, open_low=True)
            check_range(f"sections[{k}] segments", sec[1], 1, MAX_SEGMENTS, integer=True)
        if self.sections:
            total = sum(sec[0] for sec in self.sections)
            if abs(total - self.length) > 1e-9 * self.length:
                raise ValueError(f"sections: lengths sum to {total:g} m; they must sum to length={self.length:g} m")
            count = sum(sec[1] for sec in self.sections)
            if count != self.segments:
                raise ValueError(f"sections: segments sum to {count}; they must sum to segments={self.segments}")

    def section_list(self) -> tuple[tuple[float, int], ...]:
        """The (length, segments) sections, one for a uniform line."""
        return self.sections if self.sections else ((self.length, self.segments),)

    def segment_lengths(self) -> list[float]:
        """Unstretched length of each segment from the first end (m)."""
        return [length / n for length, n in self.section_list() for _ in range(n)]

    def refined(self, factor: int) -> Line:
        """The same line with every section's segment count multiplied by ``factor`` (each segment halved
        for 2): the refinement of a graded line that keeps its grading."""
        check_range("factor", factor, 1, MAX_SEGMENTS, integer=True)
        sections = tuple((length, n * factor) for length, n in self.sections)
        return dataclasses.replace(self, segments=self.segments * factor, sections=sections)

    @property
    def area(self) -> float:
        """Displaced area π d²/4 (m²)."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def weight_per_length(self) -> float:
        """Weight in water per length (N/m, + sinks): (m' − ρA) g."""
        return (self.mass_per_length - RHO * self.area) * GRAVITY

    @property
    def soft_stiffness(self) -> float:
        """EA below the knee (N)."""
        return self.axial_stiffness if self.low_load_stiffness is None else self.low_load_stiffness

    @property
    def knee_strain(self) -> float:
        """Strain at the knee of the bilinear curve (-)."""
        return self.knee_tension / self.soft_stiffness

    def damping_ba(self, segment_length: float | None = None) -> float:
        """BA (N·s) of one segment (of ``segment_length``; None: length / segments), MoorDyn's formula for
        a negative BA input (EA of the working range)."""
        root = math.sqrt(self.axial_stiffness * self.mass_per_length)
        if segment_length is None:
            return self.damping_ratio * self.length / self.segments * root
        return self.damping_ratio * segment_length * root


@dataclass(frozen=True)
class Depressor:
    """The depressor as a body: a bluff steel weight with isotropic added mass and quadratic drag."""

    mass: float = 230.0
    """Mass in air (kg) (assumed, typical V-fin depressor size)."""
    volume: float = 0.0293
    """Displaced volume (m³): 230 kg of steel at 7850 kg/m³; weight in water (M − ρV) g = 1.96 kN."""
    added_mass_coefficient: float = 0.5
    """C_a on the displaced volume (-): ½, a sphere (added mass ½ρV = 15 kg; Newman, *Marine
    Hydrodynamics*, 1977, §4.13)."""
    drag_area: float = 0.3
    """C_D·A (m²): a bluff body of ≈ 0.3 m² frontal area with C_D ≈ 1 (Hoerner 1965)."""

    def __post_init__(self) -> None:
        check_range("mass", self.mass, 0.0, 1e5, open_low=True)
        check_range("volume", self.volume, 0.0, 1e3)
        check_range("added_mass_coefficient", self.added_mass_coefficient, 0.0, 2.0)
        check_range("drag_area", self.drag_area, 0.0, 100.0)
        if self.weight <= 0.0:
            raise ValueError(
                f"depressor weight in water (mass − ρ·volume)·g = {self.weight:.4g} N must be > 0: a depressor "
                f"that floats cannot depress; use volume < {self.mass / RHO:.4g} m³ or more mass"
            )

    @property
    def weight(self) -> float:
        """Weight in water (N)."""
        return (self.mass - RHO * self.volume) * GRAVITY

    @property
    def added_mass(self) -> float:
        """Added mass ρ V C_a (kg)."""
        return RHO * self.volume * self.added_mass_coefficient


@dataclass(frozen=True)
class Float:
    """A float (or clump: negative buoyancy) clamped on the secondary cable."""

    position: float
    """Distance along the secondary cable from the fish's nose (m); it sits on the nearest node."""
    buoyancy: float
    """Net buoyancy (N, + lifts)."""
    volume: float = 0.0
    """Displaced volume (m³): added mass ρV/2 (a sphere) and its mass from the buoyancy."""
    drag_area: float = 0.0
    """C_D·A (m²)."""

    def __post_init__(self) -> None:
        check_range("position", self.position, 0.0, 1e4)
        check_range("buoyancy", self.buoyancy, -1e5, 1e5)
        check_range("volume", self.volume, 0.0, 100.0)
        check_range("drag_area", self.drag_area, 0.0, 100.0)


PRIMARY_SECTIONS = ((30.0, 8), (120.0, 10))
"""The default primary mesh, from the stern: 30 m in 8 segments of 3.75 m, then 120 m in 10 of 12 m
(finer where the stern's heave enters; chosen by the segment-convergence study of docs/waves.md)."""
SECONDARY_SECTIONS = ((35.0, 16), (15.0, 12))
"""The default secondary mesh, from the depressor: 35 m in 16 segments of 2.19 m, then the 15 m
from the float to the fish in 12 of 1.25 m (finer where the lazy wave bends and where the nose
segment went slack on the uniform 2.5 m mesh; docs/waves.md)."""


def _mesh(segments: int | None, sections: tuple[tuple[float, int], ...]) -> dict:
    """Line's segments/sections fields: uniform ``segments``, or the graded ``sections`` for None."""
    if segments is None:
        return {"segments": sum(n for _, n in sections), "sections": sections}
    return {"segments": segments}


def primary_cable(segments: int | None = None) -> Line:
    """The 150 m primary tow cable: a 0.322 in (8.2 mm) steel-armoured electromechanical cable,
    0.39 kg/m in air (3.3 N/m in water), EA 4.5 MN (≈ 45 mm² of steel armour at 100 GPa; estimates
    for a common oceanographic cable size). ``segments``: a uniform mesh of that many; None: the
    graded :data:`PRIMARY_SECTIONS`."""
    return Line(length=150.0, diameter=0.0082, mass_per_length=0.39, axial_stiffness=4.5e6,
                **_mesh(segments, PRIMARY_SECTIONS))  # fmt: skip


def secondary_cable(
    segments: int | None = None, weight_per_length: float = 0.0, low_load: bool = True, knee_tension: float = 300.0
) -> Line:
    """The 50 m secondary tether: an 8 mm braided polyester rope (EA ≈ 2×10⁵ N at ≈ 5 N/tex, McKenna,
    Hearle & O'Hear, *Handbook of Fibre Rope Technology*, 2004) in a buoyant jacket trimmed to
    ``weight_per_length`` N/m in water. Low-load behaviour (``low_load``): EA/100 (2 kN) up to a
    knee at ``knee_tension`` (300 N, a strain of 15 %), then EA. That is a compliant tether (a braid
    over an elastic core, or a rope with a shock-cord section), chosen so the tow's tension stays
    below the knee in sea state 5 at 3 m/s: a design choice that designs out snap loads, not a
    measured polyester curve (with the knee at 100 N, ≈ 1 % of the rope's ≈ 11 kN break load, the
    3 m/s tow snaps: docs/waves.md). ``segments``: a uniform mesh of that many; None: the graded
    :data:`SECONDARY_SECTIONS`."""
    area = math.pi * 0.008**2 / 4.0
    mass = RHO * area + weight_per_length / GRAVITY
    ea = 2.0e5
    return Line(
        length=50.0,
        **_mesh(segments, SECONDARY_SECTIONS),
        diameter=0.008,
        mass_per_length=mass,
        axial_stiffness=ea,
        low_load_stiffness=ea / 100.0 if low_load else None,
        knee_tension=knee_tension if low_load else 0.0,
    )


@dataclass(frozen=True)
class TowRig:
    """Ship's stern → primary cable → depressor → secondary cable → fish's nose."""

    primary: Line = field(default_factory=primary_cable)
    depressor: Depressor = field(default_factory=Depressor)
    secondary: Line = field(default_factory=lambda: secondary_cable(weight_per_length=FLOATED_WEIGHT))
    floats: tuple[Float, ...] = field(default_factory=lambda: (FLOAT,))

    def __post_init__(self) -> None:
        for name, cls in (("primary", Line), ("depressor", Depressor), ("secondary", Line)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.floats, tuple) or not all(isinstance(f, Float) for f in self.floats):
            raise TypeError("floats must be a tuple of Float")
        for f in self.floats:
            if f.position > self.secondary.length:
                raise ValueError(
                    f"floats: position={f.position!r} m is beyond the secondary cable's length "
                    f"{self.secondary.length:g} m; allowed range [0, {self.secondary.length:g}]"
                )

    @property
    def n_nodes(self) -> int:
        """Nodes of the chain: stern, primary interior, depressor, secondary interior, nose."""
        return self.primary.segments + self.secondary.segments + 1

    def with_segments(self, primary: int | None = None, secondary: int | None = None) -> TowRig:
        """The same rig with other segment counts (uniform lines: a graded line given a count is made uniform)."""
        p = self.primary if primary is None else dataclasses.replace(self.primary, segments=primary, sections=())
        s = (
            self.secondary
            if secondary is None
            else dataclasses.replace(self.secondary, segments=secondary, sections=())
        )
        return dataclasses.replace(self, primary=p, secondary=s)

    def refined(self, primary: int = 1, secondary: int = 1) -> TowRig:
        """The same rig with each line's segments multiplied (:meth:`Line.refined`: the grading kept)."""
        return dataclasses.replace(
            self, primary=self.primary.refined(primary), secondary=self.secondary.refined(secondary)
        )


LAZY_WEIGHT = 0.1
"""Weight in water of the lazy secondary tether (N/m): 5 N over 50 m (docs/waves.md, TowFishWaves-v2)."""
FLOATED_WEIGHT = 0.3
"""Weight in water of the floated rig's tether (N/m)."""
FLOAT = Float(position=15.0, buoyancy=10.0, volume=0.0015, drag_area=0.01)
"""The floated rig's float: 10 N net buoyancy (a 1.5 L syntactic-foam float), 15 m from the fish."""


def neutral_rig(**kw: Any) -> TowRig:
    """Neutrally buoyant secondary tether."""
    return TowRig(secondary=secondary_cable(**{"weight_per_length": 0.0, **kw}), floats=())


def lazy_rig(**kw: Any) -> TowRig:
    """Slightly heavy ("lazy") secondary tether: :data:`LAZY_WEIGHT` N/m."""
    return TowRig(secondary=secondary_cable(**{"weight_per_length": LAZY_WEIGHT, **kw}), floats=())


def floated_rig(**kw: Any) -> TowRig:
    """The default: a heavier tether (:data:`FLOATED_WEIGHT`) with :data:`FLOAT` 15 m from the fish (a lazy wave)."""
    return TowRig(secondary=secondary_cable(**{"weight_per_length": FLOATED_WEIGHT, **kw}), floats=(FLOAT,))


def single_cable_rig() -> TowRig:
    """No depressor: the primary cable runs the whole 200 m from the stern to the fish's nose (the
    "depressor" node is a splice of 1 g, no volume, no drag; the primary's uniform 20-segment mesh of
    7.5 m, the last 50 m in 7 segments of 7.1 m). The baseline of the seed's claim that the two-stage
    tow attenuates."""
    p = primary_cable(segments=20)
    return TowRig(
        primary=p,
        depressor=Depressor(mass=1e-3, volume=0.0, added_mass_coefficient=0.0, drag_area=0.0),
        secondary=dataclasses.replace(p, length=50.0, segments=7),
        floats=(),
    )


RIGS = {"neutral": neutral_rig, "lazy": lazy_rig, "floated": floated_rig, "single": single_cable_rig}


def rig_arg(value: Any) -> TowRig:
    """A TowRig from a TowRig, a preset name of :data:`RIGS` or a dict of TowRig's fields."""
    if isinstance(value, TowRig):
        return value
    if isinstance(value, str):
        if value not in RIGS:
            raise ValueError(f"rig={value!r} is not a preset; choose one of {sorted(RIGS)} or pass a TowRig")
        return RIGS[value]()
    if isinstance(value, Mapping):
        allowed = {f.name for f in dataclasses.fields(TowRig)}
        unknown = set(value) - allowed
        if unknown:
            raise ValueError(f"rig: unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        return TowRig(**value)
    raise TypeError(f"rig must be a TowRig, a preset name {sorted(RIGS)} or a dict, got {type(value).__name__}")
