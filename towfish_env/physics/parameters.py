"""Every physical parameter of the tow-fish, with units and sources, in one place.

The paper (Woolsey-style tow-fish, "Passive and Active Attitude Stabilization for a Tow-fish")
gives the geometry, the mass split, gamma, the spring-damper and the cable length. It does not
print the hydrodynamic coefficients; the values chosen here are documented next to each field.
Derived quantities (displaced mass, added mass from Lamb's coefficients, inertia, areas) are
computed, never hard-coded.

Actuator limits and disturbances live in :class:`ActuatorLimits` and :class:`Disturbances`;
the environment takes those, the physics takes :class:`TowFishParams`. The sea, the towing
vessel and the two cables of the waves env (:class:`SeaState`, :class:`Vessel`,
:class:`PrimaryCable`, :class:`SecondaryCable`) are defined in
:mod:`towfish_env.physics.sea_parameters` and the argument checks (:func:`check_range`,
:func:`check_flag`, :func:`format_number`) in :mod:`towfish_env.physics.checks`; both are
re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from towfish_env.physics.checks import check_flag, check_range, format_number
from towfish_env.physics.sea_parameters import (
    HS_RANGE,
    JONSWAP_GAMMA_RANGE,
    SEA_STATE_TABLE,
    TP_RANGE,
    PrimaryCable,
    SeaState,
    SecondaryCable,
    Vessel,
    check_sea_state_code,
)

__all__ = [
    "BIAS_LIMITS",
    "HS_RANGE",
    "JONSWAP_GAMMA_RANGE",
    "LATER_FIELD",
    "OVERRIDE_BOUNDS",
    "PAPER_Q",
    "PAPER_R",
    "SEA_STATE_TABLE",
    "SPEED_GRID",
    "SPEED_HALF",
    "SPEED_MID",
    "SPEED_RANGE",
    "TP_RANGE",
    "ActuatorLimits",
    "Disturbances",
    "PrimaryCable",
    "SeaState",
    "SecondaryCable",
    "TowFishParams",
    "Vessel",
    "check_flag",
    "check_range",
    "check_sea_state_code",
    "format_number",
    "lamb_coefficients",
]

SPEED_RANGE = (0.5, 3.0)
"""Documented range of nominal tow speeds V̄ (m/s): sampling mode to search mode."""
SPEED_MID = 0.5 * (SPEED_RANGE[0] + SPEED_RANGE[1])
SPEED_HALF = 0.5 * (SPEED_RANGE[1] - SPEED_RANGE[0])
"""The observation carries the speed as (V̄ − SPEED_MID) / SPEED_HALF ∈ [−1, 1]."""
SPEED_GRID = tuple(round(SPEED_RANGE[0] + k * (SPEED_RANGE[1] - SPEED_RANGE[0]) / 25, 10) for k in range(26))
"""Gain-schedule grid of the LQRs: 0.5 … 3 m/s every 0.1 m/s."""
PAPER_Q = (1000.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""Diagonal of the paper's state weight Q in cost (3), nondimensional state: depth and pitch only."""
PAPER_R = (100.0, 1.0)
"""Diagonal of the paper's input weight R in cost (3), nondimensional (δS, u_m̄)."""


def lamb_coefficients(aspect_ratio: float) -> tuple[float, float, float]:
    """Lamb's added-mass coefficients (k1, k2, k') of a prolate spheroid.

    ``aspect_ratio`` = semi-major / semi-minor axis. Returns the axial and transverse
    added-mass fractions of the displaced mass and the rotational fraction of the displaced
    fluid's pitch inertia (Lamb, *Hydrodynamics*, 6th ed., §373; Newman, *Marine
    Hydrodynamics*, 1977, §4.13).
    """
    if aspect_ratio <= 1.0:
        raise ValueError(f"aspect_ratio={aspect_ratio!r} is outside the allowed range (1, inf)")
    e = math.sqrt(1.0 - 1.0 / aspect_ratio**2)
    log_term = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * log_term - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * log_term
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_rot = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    return k1, k2, k_rot


OVERRIDE_BOUNDS = {
    "body_cd0_override": 2.0,
    "body_lift_slope_override": 10.0,
    "body_epsilon_override": 10.0,
    "tail_lift_slope_override": 2.0 * math.pi,
}
"""Upper bounds of the coefficient overrides (lower bound 0): C_D0 of a bluff body is ~1, a
slender body's C_Lα a few per radian, a wing's at most 2π (thin-aerofoil theory)."""


LATER_FIELD = {"omit_at_default": True}
"""Metadata of a field added after results were committed: configuration digests leave it out while it
has its default, so the digests (and the cached results keyed by them) of older configurations hold."""

BIAS_LIMITS = {
    "cg_offset_x": (-0.1, 0.1),
    "cg_offset_z": (-0.02, 0.02),
    "net_weight": (-100.0, 100.0),
    "fin_zero_offset_deg": (-5.0, 5.0),
    "pitch_moment_bias": (-0.05, 0.05),
}
"""Allowed values of the asymmetries (see each field); whether the actuators can trim them is
checked by the env (towfish_env.physics.trim.check_trimmable)."""


@dataclass(frozen=True)
class TowFishParams:
    """Physical parameters of the tow-fish (SI units). Defaults reproduce the paper's vehicle.

    Model switches (``include_*``) exist for the conservative-limit energy test; ``as_printed``
    reproduces the paper's printed equations, slips included (docs/model.md, "Differences from the
    printed equations").
    """

    # --- geometry and mass (paper, Section 3) ---
    length: float = 2.0
    """Spheroid length l (m). Paper: 2 m."""
    fineness: float = 4.0
    """Length / diameter of the prolate spheroid. Paper: 4:1."""
    rho: float = 1025.0
    """Sea-water density ρ (kg/m³). Standard sea water."""
    gravity: float = 9.81
    """Gravitational acceleration g (m/s²)."""
    moving_mass_fraction: float = 0.2
    """m̄ / m: share of the total mass in the moving point mass. Paper: 20 %."""
    gamma: float = 0.125
    """Offset γ of the moving mass below the symmetry axis (m). Paper: 1/8 m."""
    spring_stiffness: float = 5000.0
    """Rail spring k (N/m). Paper: 5 kN/m."""
    spring_damping: float = 1000.0
    """Rail damper b (N·s/m). Paper: 1 kN/(m/s), "critically damped"."""
    cable_length: float = 50.0
    """Secondary cable length L (m). Paper: 50 m."""

    # --- body hydrodynamics (not printed in the paper) ---
    body_skin_friction: float = 0.004
    """Turbulent skin-friction coefficient C_f in Hoerner's streamlined-body drag formula
    C_D0 = C_f (3 l/d + 4.5 (d/l)^0.5 + 21 (d/l)^2) (Hoerner, *Fluid-Dynamic Drag*, 1965,
    ch. 6, eq. 27; frontal-area basis). 0.004 ≈ ITTC-57 line at Re ≈ 10^6–10^7 plus roughness."""
    body_lift_slope_d2: float = 1.2
    """Body lift slope per radian on the d² reference area (Hoerner, *Fluid-Dynamic Lift*, 1985,
    ch. 19; used for the REMUS AUV by Prestero, MIT thesis 2001, c_ydβ = 1.2). Converted to the
    frontal-area basis in :attr:`body_lift_slope`."""

    # --- stern planes (paper: two planes, aspect ratio 3, "length 1/4 m") ---
    tail_chord: float = 0.25
    """Stern-plane chord (m). The paper's "length of 1/4 m" read as chord: with 0.25 m read as
    span the fish is statically unstable open loop, contradicting the paper's premise (see
    docs/model.md, "Assumptions and choices the paper leaves open")."""
    tail_aspect_ratio: float = 3.0
    """Stern-plane aspect ratio AR = span / chord. Paper: 3."""
    tail_count: int = 2
    """Number of stern planes. Paper: 2."""
    tail_cd0: float = 0.008
    """Section zero-lift drag of a symmetric NACA 0012 at Re ≈ 10^6 (Abbott & von Doenhoff,
    *Theory of Wing Sections*, 1959, appendix IV)."""
    tail_oswald: float = 0.9
    """Oswald span efficiency e of the planes in ε = 1/(π e AR) (finite-wing theory)."""

    # --- model options ---
    tail_pitch_damping: bool = False
    """Add the tail angle of attack due to pitch rate, (l/2)Ω2/V (real physics, not in paper)."""
    include_viscous: bool = True
    """Body and stern-plane lift and drag. False only for the conservative-limit tests."""
    include_cable: bool = True
    """Towing force F̄ at the nose. False only for the conservative-limit tests."""
    include_spring_damper: bool = True
    """Rail spring and damper. False only for the conservative-limit tests."""
    as_printed: bool = False
    """Reproduce the paper's printed equations exactly, with the three slips of docs/model.md:
    no m̄γ in the (Ω2, v1) inertia entries, no gravity along the rail, and the wrong sign of the
    cable torque. Not physically consistent: energy is not conserved."""

    # --- TowFish-v1 physics (all off by default: TowFish-v0 and the paper's model) ---
    fin_added_mass_factor: float = 0.0
    """Stern-plane added mass as a multiple of strip theory (dimensionless, [0, 5]; 0 = off as in
    the paper, 1 = TowFish-v1). Each plane's strips are 2-D flat plates moving normal to their
    plane, ρπ(c/2)² per unit span (Newman, *Marine Hydrodynamics*, 1977, §4.13 and table 4.1;
    fin terms as in Prestero, MIT thesis 2001, §4.3): Z_f = n ρ π (c/2)² s at x = −l/2. It enters
    the generalized inertia (so the conservative limit still conserves energy)."""
    kick_angular_impulse: bool = False
    """A pitch kick is a torque impulse on the hull: it changes the angular momentum Π2 and leaves
    the linear and rail momenta unchanged (scaled so the pitch-rate jump is the drawn ΔΩ2). False
    (TowFish-v0): the kick sets ΔΩ2 alone, which implies rail and surge impulses of m̄γΔΩ2."""
    cable_nose_aft: bool = False
    """Cable angle with the nose's aft motion: horizontal distance to the depressor
    L + (l/2)(1 − cos θ) instead of L (second order in θ; geometry of the nose tow)."""

    # --- asymmetries (TowFish-v1 parameters, all 0 = the symmetric, neutrally buoyant fish) ---
    cg_offset_x: float = field(default=0.0, metadata=LATER_FIELD)
    """Longitudinal offset x_g (m, + forward) of the hull's centre of gravity (the mass m − m̄
    besides the moving mass) from the centre of buoyancy: a ballasting error. Its weight
    (m − m̄) g then pitches the fish by −(m − m̄) g (x_g cos θ + z_g sin θ). Only the static
    weight moment is modelled; the offset's inertial coupling (m − m̄) x_g in 𝕀 is left out.
    Allowed [−0.1, 0.1] m; documented draw range: towfish_env.envs.towfish_v1.BIAS_RANGES."""
    cg_offset_z: float = field(default=0.0, metadata=LATER_FIELD)
    """Vertical offset z_g (m, + down) of the hull's centre of gravity: adds (m − m̄) g z_g to the
    hydrostatic pitch stiffness m̄ g γ (no moment at θ = 0 alone). Allowed [−0.02, 0.02] m: at
    z_g = −m̄γ/(m − m̄) ≈ −0.031 m the fish would lose its hydrostatic pitch stiffness."""
    net_weight: float = field(default=0.0, metadata=LATER_FIELD)
    """Weight minus buoyancy ΔW (N, + heavy), acting at the centre of buoyancy along the vertical
    (body axes: (−ΔW sin θ, ΔW cos θ)); a ballast error or a density change. The mass matrix is
    kept (|ΔW| is < 1 % of the 2.6 kN displacement). Allowed [−100, 100] N."""
    fin_zero_offset_deg: float = field(default=0.0, metadata=LATER_FIELD)
    """Fin zero offset δ0 (deg): the planes sit at δS + δ0 when the servo reports δS (a rigging or
    encoder zero error). The env observes and limits the reported angle. Allowed [−5, 5] deg."""
    pitch_moment_bias: float = field(default=0.0, metadata=LATER_FIELD)
    """Hydrodynamic pitching-moment coefficient C_M0 at zero angle of attack (-, + nose-up): a moment
    C_M0 ½ρV² S l (S the frontal area, V the flow speed) from an asymmetric appendage (sensor pod,
    tow bridle fairing). Allowed [−0.05, 0.05]."""

    # --- coefficient overrides (None = the documented estimate above; used by randomization) ---
    body_cd0_override: float | None = None
    """Body C_D0 on the frontal area (dimensionless, >= 0) instead of Hoerner's formula."""
    body_lift_slope_override: float | None = None
    """Body C_Lα per radian on the frontal area (>= 0) instead of the REMUS-based 1.53 /rad."""
    body_epsilon_override: float | None = None
    """Body drag-due-to-lift factor ε (>= 0) instead of 1/C_Lα."""
    tail_lift_slope_override: float | None = None
    """Stern-plane C_Lα per radian (>= 0) instead of the Helmbold value 2πAR/(AR + 2)."""

    def __post_init__(self) -> None:
        positive = (
            "length",
            "rho",
            "gravity",
            "spring_stiffness",
            "spring_damping",
            "cable_length",
            "body_skin_friction",
            "body_lift_slope_d2",
            "tail_chord",
            "tail_aspect_ratio",
            "tail_cd0",
            "tail_oswald",
        )
        for name in positive:
            check_range(name, getattr(self, name), 0.0, math.inf, open_low=True)
        check_range("fineness", self.fineness, 1.0, math.inf, open_low=True)
        check_range("moving_mass_fraction", self.moving_mass_fraction, 0.0, 0.9, open_low=True)
        check_range("gamma", self.gamma, -self.diameter / 2, self.diameter / 2)
        check_range("tail_count", self.tail_count, 0, 4, integer=True)
        flags = ("tail_pitch_damping", "include_viscous", "include_cable", "include_spring_damper", "as_printed")
        for name in (*flags, "kick_angular_impulse", "cable_nose_aft"):
            check_flag(name, getattr(self, name))
        check_range("fin_added_mass_factor", self.fin_added_mass_factor, 0.0, 5.0)
        for name, (low, high) in BIAS_LIMITS.items():
            check_range(name, getattr(self, name), low, high)
        for name, high in OVERRIDE_BOUNDS.items():
            value = getattr(self, name)
            if value is not None:
                check_range(name, value, 0.0, high)

    # --- derived geometry and mass ---
    @property
    def has_bias(self) -> bool:
        """True if any asymmetry (:data:`BIAS_LIMITS` field) is non-zero."""
        return any(getattr(self, name) != 0.0 for name in BIAS_LIMITS)

    @property
    def hull_weight(self) -> float:
        """Weight (m − m̄) g of the hull besides the moving mass (N): the weight the CG offsets move."""
        return (self.mass - self.moving_mass) * self.gravity

    @property
    def diameter(self) -> float:
        """Maximum diameter d = l / fineness (m)."""
        return self.length / self.fineness

    @property
    def volume(self) -> float:
        """Spheroid volume 4/3 π a b² (m³)."""
        return 4.0 / 3.0 * math.pi * (self.length / 2) * (self.diameter / 2) ** 2

    @property
    def mass(self) -> float:
        """Total mass m = displaced mass ρ·volume (kg): neutrally buoyant."""
        return self.rho * self.volume

    @property
    def moving_mass(self) -> float:
        """Point mass m̄ (kg)."""
        return self.moving_mass_fraction * self.mass

    @property
    def added_mass(self) -> tuple[float, float, float]:
        """Added mass along 1 and 3 (kg) and added pitch inertia (kg·m²), Lamb's coefficients."""
        k1, k2, k_rot = lamb_coefficients(self.fineness)
        a, b = self.length / 2, self.diameter / 2
        displaced_inertia = self.mass * (a**2 + b**2) / 5.0
        return k1 * self.mass, k2 * self.mass, k_rot * displaced_inertia

    @property
    def m1(self) -> float:
        """Axial generalized mass m + X (kg)."""
        return self.mass + self.added_mass[0]

    @property
    def fin_added_mass(self) -> float:
        """Strip-theory heave added mass Z_f of all stern planes (kg), times the factor."""
        span = self.tail_aspect_ratio * self.tail_chord
        return self.fin_added_mass_factor * self.tail_count * self.rho * math.pi * (self.tail_chord / 2) ** 2 * span

    @property
    def fin_coupling(self) -> float:
        """(Ω2, v3) entry Z_f·l/2 of the planes' added mass at x = −l/2 (kg·m): their normal
        velocity is v3 + (l/2)Ω2, kinetic energy ½ Z_f (v3 + (l/2)Ω2)²."""
        return self.fin_added_mass * self.length / 2

    @property
    def m3(self) -> float:
        """Normal generalized mass m + Z (+ Z_f of the planes) (kg)."""
        return self.mass + self.added_mass[1] + self.fin_added_mass

    @property
    def pitch_inertia(self) -> float:
        """J: pitch inertia of the uniform (1 − m̄/m) share plus added inertia (+ Z_f (l/2)²) (kg·m²)."""
        a, b = self.length / 2, self.diameter / 2
        uniform_mass = self.mass - self.moving_mass
        fins = self.fin_added_mass * (self.length / 2) ** 2
        return uniform_mass * (a**2 + b**2) / 5.0 + self.added_mass[2] + fins

    # --- derived hydrodynamics ---
    @property
    def body_area(self) -> float:
        """Body reference area: frontal area π d²/4 (m²)."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def body_cd0(self) -> float:
        """Body zero-lift drag coefficient (frontal area), Hoerner's formula (or the override)."""
        if self.body_cd0_override is not None:
            return float(self.body_cd0_override)
        r = 1.0 / self.fineness
        return self.body_skin_friction * (3.0 * self.fineness + 4.5 * math.sqrt(r) + 21.0 * r**2)

    @property
    def body_lift_slope(self) -> float:
        """Body lift slope C_Lα per radian on the frontal area (or the override)."""
        if self.body_lift_slope_override is not None:
            return float(self.body_lift_slope_override)
        return self.body_lift_slope_d2 * self.diameter**2 / self.body_area

    @property
    def body_epsilon(self) -> float:
        """Body drag-due-to-lift factor ε = 1/C_Lα: the normal force tilted by α (slender body)."""
        if self.body_epsilon_override is not None:
            return float(self.body_epsilon_override)
        return 1.0 / self.body_lift_slope

    @property
    def tail_area(self) -> float:
        """Planform area of all stern planes (m²): count · AR · chord²."""
        return self.tail_count * self.tail_aspect_ratio * self.tail_chord**2

    @property
    def tail_lift_slope(self) -> float:
        """Stern-plane C_Lα = 2π AR / (AR + 2) per radian (finite-wing theory, Helmbold form)."""
        if self.tail_lift_slope_override is not None:
            return float(self.tail_lift_slope_override)
        ar = self.tail_aspect_ratio
        return 2.0 * math.pi * ar / (ar + 2.0)

    @property
    def tail_epsilon(self) -> float:
        """Stern-plane induced-drag factor ε = 1 / (π e AR)."""
        return 1.0 / (math.pi * self.tail_oswald * self.tail_aspect_ratio)

    @property
    def zero_lift_drag_area(self) -> float:
        """Σ C_D0·S of body and planes (m²); F̄ = this × ½ρV̄²."""
        if not self.include_viscous:
            return 0.0
        return self.body_cd0 * self.body_area + self.tail_cd0 * self.tail_area

    def tow_force(self, speed: float) -> float:
        """Trim towing force F̄ (N) at nominal speed V̄: the total zero-lift drag."""
        if not self.include_cable:
            return 0.0
        return self.zero_lift_drag_area * 0.5 * self.rho * speed**2

    def as_dict(self) -> dict[str, float | bool | int]:
        """The constructor fields, for logging and configs."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ActuatorLimits:
    """Actuator limits, the paper's future work. ``None`` disables a limit."""

    fin_max_deg: float | None = 25.0
    """Stern-plane deflection limit |δS| (deg)."""
    fin_rate_deg_s: float | None = 60.0
    """Stern-plane slew-rate limit (deg/s), typical of small electric servos."""
    fin_servo_tau: float = 0.0
    """First-order servo time constant (s); 0 = ideal servo (Fossen's REMUS uses 0.1 s)."""
    fin_rate_exact: bool = False
    """Integrate the applied fin angle exactly (TowFish-v1): δ̇ = clip((δ_cmd − δ)/τ, ±rate) (a pure
    ramp for τ = 0) solved in closed form, the RK4 sub-step that holds the instant where the rate
    limit stops binding split there, δ evaluated at each RK4 stage time: 4th order. False
    (TowFish-v0): δ moves once per sub-step and is held through it (first order when rate limited)."""
    rail_max: float | None = 0.25
    """Travel stops of the moving mass |r1| (m)."""
    force_max: float | None = 200.0
    """Moving-mass actuator force limit |u_m̄| (N): a friction-limited lead-screw drive."""

    def __post_init__(self) -> None:
        for name, high in (("fin_max_deg", 90.0), ("fin_rate_deg_s", 1e4), ("rail_max", 0.9), ("force_max", 1e6)):
            value = getattr(self, name)
            if value is not None:
                check_range(name, value, 0.0, high, open_low=True)
        check_range("fin_servo_tau", self.fin_servo_tau, 0.0, 10.0)
        check_flag("fin_rate_exact", self.fin_rate_exact)

    @classmethod
    def unlimited(cls) -> ActuatorLimits:
        """No saturation, no stops: the paper's Section 3 setting."""
        return cls(fin_max_deg=None, fin_rate_deg_s=None, fin_servo_tau=0.0, rail_max=None, force_max=None)


@dataclass(frozen=True)
class Disturbances:
    """Random pitch-rate kicks: a Poisson process with normally distributed amplitude."""

    kick_rate: float = 0.1
    """Mean number of kicks per second (1/s); 0 disables them."""
    kick_std_deg_s: float = 10.0
    """Standard deviation of the pitch-rate jump ΔΩ2 of a kick (deg/s)."""

    def __post_init__(self) -> None:
        check_range("kick_rate", self.kick_rate, 0.0, 10.0)
        check_range("kick_std_deg_s", self.kick_std_deg_s, 0.0, 360.0)
