"""Parameters of the 6-DOF tow-fish (:mod:`towfish_env.physics.dynamics3d`): SI units, a source for each.

The longitudinal coefficients are not repeated here: :attr:`TowFish3DParams.longitudinal` is a
:class:`~towfish_env.physics.parameters.TowFishParams` (default: TowFish-v1's physics), the one source
of the geometry, masses, Lamb's added mass, the body's and the stern planes' lift and drag, the rail
spring-damper and the cable. This module adds only what the lateral-directional motion needs:

* the rudder: a vertical pair of fins (upper and lower, a cruciform tail as on REMUS, Prestero 2001),
  each of the stern planes' planform and section unless given;
* the lateral rail of the moving mass (its spring-damper, stops and force limit);
* the spanwise centre of pressure of each fin (for the fins' roll damping);
* the hull's roll inertia and the fins' strip-theory roll added inertia (derived, not parameters).
"""

from __future__ import annotations

import dataclasses
import math

from towfish_env.physics.checks import check_flag, check_range
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

__all__ = ["LONGITUDINAL_V1", "TowFish3DLimits", "TowFish3DParams"]

LONGITUDINAL_V1 = TowFishParams(
    fin_added_mass_factor=1.0, tail_pitch_damping=True, kick_angular_impulse=True, cable_nose_aft=True
)
"""TowFish-v1's longitudinal physics (the fields ``towfish_env.envs.towfish_v1.V1_PHYSICS`` turns on;
the physics layer cannot import the env, so ``tests/test_towfish3d_physics.py`` checks they agree)."""


@dataclasses.dataclass(frozen=True)
class TowFish3DParams:
    """Physical parameters of the 6-DOF tow-fish. Defaults: TowFish-v1's fish with a cruciform tail."""

    longitudinal: TowFishParams = LONGITUDINAL_V1
    """Everything the longitudinal model has (geometry, masses, hull and stern-plane hydrodynamics, rail,
    cable, the ``include_*`` switches of the conservative limit). ``fin_added_mass_factor`` also scales the
    rudder's added mass, ``tail_pitch_damping`` also adds the rudder's yaw-rate angle −(l/2)r/V.
    ``as_printed`` and the asymmetries (``has_bias``) are not modelled in 3-D and are refused."""
    rudder_count: int = 2
    """Vertical fins at the tail, x = −l/2: 2 = upper and lower (symmetric about the axis, so the rudder
    force makes no roll moment at trim), 0 = none."""
    rudder_chord: float | None = None
    """Rudder fin chord (m); None = the stern planes' ``tail_chord`` (0.25 m)."""
    rudder_aspect_ratio: float | None = None
    """Rudder fin aspect ratio span/chord; None = the stern planes' (3). C_Lα = 2πAR/(AR + 2) (Helmbold),
    ε = 1/(π e AR) with the planes' Oswald factor, as for the stern planes."""
    rudder_cd0: float | None = None
    """Rudder section zero-lift drag; None = the stern planes' ``tail_cd0`` (NACA 0012, Abbott & von
    Doenhoff 1959). It adds to the towing force F̄ (the trim's zero-lift drag); 0 gives TowFish-v1's surge."""
    fin_span_station: float = 0.5
    """Spanwise centre of pressure of each fin as a fraction of its span from the root on the axis (-):
    0.5 = the centroid of a constant-chord fin (elliptic loading would give 4/(3π) = 0.42). The fin's normal
    velocity there includes the roll rate (p y for the planes, −p z for the rudder)."""
    fin_roll_damping: bool = True
    """Include the roll rate in each fin's angle of attack (quasi-steady, the fins' roll damping; with it
    off nothing damps roll: the hull is a body of revolution)."""
    include_rail_damping: bool = True
    """The rail dampers b, b_y (with ``longitudinal.include_spring_damper``). False only for the conservative-limit
    test with the springs on: a conservative system whose masses stay on their rails."""
    lateral_spring_stiffness: float = 5000.0
    """Lateral rail spring k_y (N/m): the paper's 5 kN/m, the same actuator turned sideways."""
    lateral_spring_damping: float = 1000.0
    """Lateral rail damper b_y (N·s/m): the paper's 1 kN/(m/s)."""

    def __post_init__(self) -> None:
        if not isinstance(self.longitudinal, TowFishParams):
            raise TypeError(f"longitudinal must be a TowFishParams, got {type(self.longitudinal).__name__}")
        if self.longitudinal.as_printed:
            raise ValueError("longitudinal.as_printed=True is not modelled in 3-D; allowed: False")
        if self.longitudinal.has_bias:
            raise ValueError("longitudinal asymmetries (cg_offset_x, ...) are not modelled in 3-D; allowed: all 0")
        check_range("rudder_count", self.rudder_count, 0, 2, integer=True)
        if self.rudder_count == 1:
            raise ValueError("rudder_count=1 is not allowed; choose 0 or 2 (upper and lower fin)")
        for name in ("rudder_chord", "rudder_aspect_ratio"):
            if getattr(self, name) is not None:
                check_range(name, getattr(self, name), 0.0, 10.0, open_low=True)
        if self.rudder_cd0 is not None:
            check_range("rudder_cd0", self.rudder_cd0, 0.0, 1.0)
        check_range("fin_span_station", self.fin_span_station, 0.0, 1.0)
        check_flag("fin_roll_damping", self.fin_roll_damping)
        check_flag("include_rail_damping", self.include_rail_damping)
        check_range("lateral_spring_stiffness", self.lateral_spring_stiffness, 0.0, 1e6)
        check_range("lateral_spring_damping", self.lateral_spring_damping, 0.0, 1e6)

    # --- masses and inertias -------------------------------------------------------------------
    @property
    def hull_mass(self) -> float:
        """m − m̄: the uniformly distributed hull mass (kg)."""
        lon = self.longitudinal
        return lon.mass - lon.moving_mass

    @property
    def hull_inertia(self) -> tuple[float, float, float]:
        """Principal inertias of the uniform hull about the centre (kg·m²): (2/5) b² and (a² + b²)/5 times m − m̄."""
        lon = self.longitudinal
        a, b = lon.length / 2, lon.diameter / 2
        return 0.4 * b * b * self.hull_mass, (a * a + b * b) / 5 * self.hull_mass, (a * a + b * b) / 5 * self.hull_mass

    @property
    def hull_added_mass(self) -> tuple[float, float, float, float, float, float]:
        """Lamb's added mass of the spheroid, diag(X, Y, Z, K, M, N) (kg, kg·m²): Y = Z, M = N, K = 0 (a body
        of revolution sheds no fluid in roll). The same numbers as the longitudinal model's."""
        x_a, z_a, m_a = self.longitudinal.added_mass
        return x_a, z_a, z_a, 0.0, m_a, m_a

    # --- fins ------------------------------------------------------------------------------------
    @property
    def plane_span(self) -> float:
        """Span of one stern plane (m): AR · chord."""
        lon = self.longitudinal
        return lon.tail_aspect_ratio * lon.tail_chord

    @property
    def rudder_chord_m(self) -> float:
        return self.longitudinal.tail_chord if self.rudder_chord is None else float(self.rudder_chord)

    @property
    def rudder_ar(self) -> float:
        return self.longitudinal.tail_aspect_ratio if self.rudder_aspect_ratio is None else self.rudder_aspect_ratio

    @property
    def rudder_span(self) -> float:
        """Span of one rudder fin (m)."""
        return self.rudder_ar * self.rudder_chord_m

    @property
    def rudder_area(self) -> float:
        """Planform area of all rudder fins (m²)."""
        return self.rudder_count * self.rudder_span * self.rudder_chord_m

    @property
    def rudder_lift_slope(self) -> float:
        """Rudder C_Lα = 2πAR/(AR + 2) per radian (Helmbold; the planes' override applies to the planes only)."""
        ar = self.rudder_ar
        return 2.0 * math.pi * ar / (ar + 2.0)

    @property
    def rudder_epsilon(self) -> float:
        """Rudder induced-drag factor 1/(π e AR), e the planes' Oswald factor."""
        return 1.0 / (math.pi * self.longitudinal.tail_oswald * self.rudder_ar)

    @property
    def rudder_cd0_value(self) -> float:
        return self.longitudinal.tail_cd0 if self.rudder_cd0 is None else float(self.rudder_cd0)

    @property
    def rudder_added_mass(self) -> float:
        """Strip-theory sway added mass Y_f of the rudder fins (kg): n ρ π (c/2)² s (Newman 1977, table 4.1),
        times ``fin_added_mass_factor``, at x = −l/2 as the planes' Z_f."""
        lon = self.longitudinal
        c = self.rudder_chord_m
        return lon.fin_added_mass_factor * self.rudder_count * lon.rho * math.pi * (c / 2) ** 2 * self.rudder_span

    @property
    def fin_roll_added_inertia(self) -> float:
        """Roll added inertia of all fins (kg·m²): each strip at distance s' from the axis moves normal to its fin
        with p s', so ∫ ρπ(c/2)² s'² ds' = Z s²/3 per fin set, for planes (Z_f) and rudder (Y_f) rooted on the axis."""
        return (
            self.longitudinal.fin_added_mass * self.plane_span**2 / 3 + self.rudder_added_mass * self.rudder_span**2 / 3
        )

    @property
    def plane_station(self) -> float:
        """Spanwise centre of pressure y_cp of one stern plane (m)."""
        return self.fin_span_station * self.plane_span

    @property
    def rudder_station(self) -> float:
        """Spanwise centre of pressure z_cp of one rudder fin (m)."""
        return self.fin_span_station * self.rudder_span

    # --- towing ------------------------------------------------------------------------------------
    @property
    def zero_lift_drag_area(self) -> float:
        """Σ C_D0 S of hull, planes and rudder (m²)."""
        lon = self.longitudinal
        if not lon.include_viscous:
            return 0.0
        return lon.zero_lift_drag_area + self.rudder_cd0_value * self.rudder_area

    def tow_force(self, speed: float) -> float:
        """Trim towing force F̄ (N): the zero-lift drag of hull and all fins at ``speed``."""
        if not self.longitudinal.include_cable:
            return 0.0
        return self.zero_lift_drag_area * 0.5 * self.longitudinal.rho * speed**2


@dataclasses.dataclass(frozen=True)
class TowFish3DLimits:
    """Actuator limits of the 6-DOF fish. ``longitudinal``: the stern planes and the longitudinal rail (v1's)."""

    longitudinal: ActuatorLimits = dataclasses.field(default_factory=ActuatorLimits)
    rudder_max_deg: float = 25.0
    """Rudder deflection limit |δR| (deg): the stern planes' servo."""
    rudder_rate_deg_s: float = 60.0
    """Rudder slew-rate limit (deg/s)."""
    lateral_rail_max: float = 0.1
    """Lateral stops |r_y| (m): the hull's half-width at γ = 0.125 m below the axis is 0.217 m, less the
    mass's own size."""
    lateral_force_max: float = 200.0
    """Lateral actuator force limit |u_y| (N): the longitudinal drive's 200 N."""

    def __post_init__(self) -> None:
        lon = self.longitudinal
        if not isinstance(lon, ActuatorLimits):
            raise TypeError(f"longitudinal must be an ActuatorLimits, got {type(lon).__name__}")
        if None in (lon.fin_max_deg, lon.fin_rate_deg_s, lon.rail_max, lon.force_max):
            raise ValueError("longitudinal limits must all be finite in 3-D (fin_max_deg, fin_rate_deg_s, ...)")
        if lon.fin_servo_tau != 0.0:
            raise ValueError(f"longitudinal.fin_servo_tau={lon.fin_servo_tau!r} is not modelled in 3-D; allowed: 0")
        check_range("rudder_max_deg", self.rudder_max_deg, 0.0, 90.0, open_low=True)
        check_range("rudder_rate_deg_s", self.rudder_rate_deg_s, 0.0, 1e4, open_low=True)
        check_range("lateral_rail_max", self.lateral_rail_max, 0.0, 0.2, open_low=True)
        check_range("lateral_force_max", self.lateral_force_max, 0.0, 1e6, open_low=True)
