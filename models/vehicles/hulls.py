"""The boat's hulls (``[vehicle] hull``): an 8 m launch, a 30 m workboat and a 100 m ship.

Each hull is a box-like body of waterline length ``L``, beam ``B`` and depth ``D`` (keel to deck at
side) carrying a superstructure (cabin, deckhouse, accommodation block).  Its buoyancy is a grid
of ``n_long x n_trans`` body-fixed vertical prisms (strips) over the waterplane, each of area
``C_wp L B / n`` and standing on the keel plane; a prism ends at the deck, or at the top of the
superstructure where it lies under it (``boat.py`` integrates them against the wave surface).  For
this strip model the linear hydrostatics are the textbook ones, on the strip grid:

* displacement ``V = m / rho``, draft ``T = V / A_wp`` (wall-sided: ``C_B = C_wp``), ``KB = T / 2``;
* ``BM_T = A_col sum(y_i^2) / V``, ``BM_L = A_col sum(x_i^2) / V``; ``GM = KB + BM - KG``.

The launch keeps its centre of gravity (KG = 0.70 m); the workboat and the ship take the KG that
gives their design metacentric height ``gm_t_m`` (typical of the class: 1.2 m for both; e.g.
Barrass & Derrett, *Ship Stability for Masters and Mates*, 2012: 0.15 m minimum by IMO, cargo
ships 0.5-2 m).

Natural periods (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2011,
section 4.3.2, uncoupled linear modes), with the added masses as fractions of the rigid body's:

* heave ``T3 = 2 pi sqrt(m (1 + a33) / (rho g A_wp))``;
* roll ``T4 = 2 pi sqrt(I_xx (1 + a44) / (rho g V GM_T))``;
* pitch ``T5 = 2 pi sqrt(I_yy (1 + a55) / (rho g V GM_L))``.

The roll radius of gyration ``k_xx`` of the workboat and the ship is set so that ``T4`` equals the
IMO rolling-period formula (IMO 2008 Intact Stability Code, Part A, 2.3.4:
``T = 2 C B / sqrt(GM)``, ``C = 0.373 + 0.023 B / T - 0.043 L / 100``), i.e.
``k_xx sqrt(1 + a44) = C B sqrt(g) / pi``: 0.44 B (workboat) and 0.36 B (ship), within the
0.35-0.45 B usual for ships (ITTC 7.5-02-07-02.1).  Heave and pitch of ships are heavily damped
and their added masses large (``a33 ~ 1``, ``a55 ~ 1``: Journee & Massie, *Offshore
Hydromechanics*, 2001, ch. 7); roll is lightly damped (damping ratio 0.05-0.15 with bilge keels,
Himeno 1981).

Resistance and manoeuvring (surge, sway, yaw damping, rudder, thrust) scale from the launch's by
the mass and the length (Froude similarity of the hull forces: surge ``X_u ~ m / sqrt(L)``,
``X_uu ~ m / L``; sway ``Y_v ~ m / sqrt(L)``); the yaw damping of the larger hulls is set so that
their design turn (radius ``turn_radius_L`` boat lengths at 5 m/s) takes half the rudder.
"""

from __future__ import annotations

import dataclasses
import math

G0 = 9.80665
RHO_WATER = 1025.0


@dataclasses.dataclass(frozen=True)
class Hull:
    """One hull's particulars (inputs; :func:`particulars` derives the rest)."""

    name: str
    length_m: float
    beam_m: float
    depth_m: float                    # keel to deck at side
    mass_kg: float
    c_wp: float                       # waterplane coefficient
    n_long: int
    n_trans: int
    kg_m: float | None                # centre of gravity above the keel (None: from gm_t_m)
    gm_t_m: float | None              # design transverse metacentric height (None: from kg_m)
    k_xx_m: float | None              # roll radius of gyration (None: from the IMO rolling period)
    k_yy_L: float                     # pitch and yaw radius of gyration / L
    a33: float                        # heave added mass / m
    a44: float                        # roll added inertia / I_xx
    a55: float                        # pitch (and yaw) added inertia / I_yy
    a_horiz: float                    # surge and sway added mass / m
    zeta3: float                      # damping ratios of heave, roll, pitch
    zeta4: float
    zeta5: float
    zeta4_q: float                    # quadratic roll damping: its equivalent damping ratio at 10 deg
    #: superstructure: x range (m, from the CoM along x), half breadth (m), height above the deck (m)
    super_x_m: tuple[float, float]
    super_half_breadth_m: float
    super_height_m: float
    max_roll_deg: float               # the physics guard's heel limit (capsized)
    max_pitch_deg: float
    turn_radius_L: float              # the smallest planned turning circle, boat lengths
    rudder_area_m2: float
    prop_disk_m2: float
    imu_x_m: float                    # the IMU site ahead of the CoM (m); mast height above the deck
    mast_m: float


#: the launch: the original 8 m boat (boat.xml), its mass, size, inertia and centre of gravity unchanged,
#: its buoyancy now 8 x 6 strips; its cabin (2.4 m x 2.0 m, 1.0 m above the deck) is buoyant, so that
#: it rights itself beyond 51 deg (positive GZ to about 85 deg)
LAUNCH = Hull("launch", 8.0, 2.6, 1.2, 3500.0, 0.8, 8, 6, kg_m=0.70, gm_t_m=None, k_xx_m=0.40 * 2.6,
              k_yy_L=0.25, a33=0.5, a44=0.2, a55=0.2, a_horiz=0.2, zeta3=0.3, zeta4=0.2, zeta5=0.3, zeta4_q=0.0,
              super_x_m=(-0.7, 1.7), super_half_breadth_m=1.0, super_height_m=1.0, max_roll_deg=60.0,
              max_pitch_deg=30.0, turn_radius_L=2.0, rudder_area_m2=0.15, prop_disk_m2=0.12, imu_x_m=0.5,
              mast_m=1.5)
#: a 30 m workboat / survey vessel: 300 t, B 8 m, D 3.6 m, GM 1.2 m; deckhouse 12 m x 6 m, 3 m high
WORKBOAT = Hull("workboat", 30.0, 8.0, 3.6, 300e3, 0.78, 10, 6, kg_m=None, gm_t_m=1.2, k_xx_m=None,
                k_yy_L=0.25, a33=1.0, a44=0.2, a55=1.0, a_horiz=0.1, zeta3=0.25, zeta4=0.1, zeta5=0.25, zeta4_q=0.3,
                super_x_m=(-3.0, 9.0), super_half_breadth_m=3.0, super_height_m=3.0, max_roll_deg=50.0,
                max_pitch_deg=20.0, turn_radius_L=3.0, rudder_area_m2=0.018 * 30.0 * 1.6, prop_disk_m2=1.8,
                imu_x_m=2.0, mast_m=6.0)
#: a 100 m ship (coastal cargo / offshore vessel): 7000 t, B 16 m, D 9 m, GM 1.2 m; accommodation
#: block aft, 15 m x 14 m, 10 m high
SHIP = Hull("ship", 100.0, 16.0, 9.0, 7.0e6, 0.80, 12, 6, kg_m=None, gm_t_m=1.2, k_xx_m=None, k_yy_L=0.25,
            a33=1.0, a44=0.2, a55=1.0, a_horiz=0.05, zeta3=0.2, zeta4=0.1, zeta5=0.2, zeta4_q=0.3, super_x_m=(-45.0, -30.0),
            super_half_breadth_m=7.0, super_height_m=10.0, max_roll_deg=50.0, max_pitch_deg=15.0,
            turn_radius_L=4.0, rudder_area_m2=0.018 * 100.0 * 5.3, prop_disk_m2=16.0, imu_x_m=5.0, mast_m=25.0)
HULLS: dict[str, Hull] = {h.name: h for h in (LAUNCH, WORKBOAT, SHIP)}


def strip_offsets(h: Hull) -> tuple[list[float], list[float]]:
    """The strip centres along x and y (m, from the CoM's vertical), cell centres of the grid."""
    dx, dy = h.length_m / h.n_long, h.beam_m / h.n_trans
    xs = [-0.5 * h.length_m + (i + 0.5) * dx for i in range(h.n_long)]
    ys = [-0.5 * h.beam_m + (j + 0.5) * dy for j in range(h.n_trans)]
    return xs, ys


def imo_roll_period_s(h: Hull, gm_m: float, draft_m: float) -> float:
    """IMO 2008 IS Code rolling period ``2 C B / sqrt(GM)`` (s)."""
    c = 0.373 + 0.023 * h.beam_m / draft_m - 0.043 * h.length_m / 100.0
    return 2.0 * c * h.beam_m / math.sqrt(gm_m)


def particulars(h: Hull, g: float = G0) -> dict[str, float]:
    """The derived hydrostatics, inertia, natural periods and damping coefficients of a hull.

    Returns
    -------
    dict: ``volume_m3, draft_m, waterplane_area_m2, kb_m, bm_t_m, bm_l_m, kg_m, gm_t_m, gm_l_m,
    I_xx, I_yy, I_zz`` (kg m^2), ``T_heave_s, T_roll_s, T_pitch_s`` (Fossen 2011 4.3.2),
    ``T_roll_imo_s``, ``C33`` (N s/m), ``C44, C55`` (N m s/rad): linear damping giving ``zeta3..5``.
    """
    V = h.mass_kg / RHO_WATER
    A_wp = h.c_wp * h.length_m * h.beam_m
    T = V / A_wp
    n = h.n_long * h.n_trans
    xs, ys = strip_offsets(h)
    A_col = A_wp / n
    sy2 = h.n_long * sum(y * y for y in ys)
    sx2 = h.n_trans * sum(x * x for x in xs)
    bm_t, bm_l, kb = A_col * sy2 / V, A_col * sx2 / V, 0.5 * T
    if h.kg_m is not None:
        kg = h.kg_m
    else:
        kg = kb + bm_t - float(h.gm_t_m)
    gm_t, gm_l = kb + bm_t - kg, kb + bm_l - kg
    m = h.mass_kg
    if h.k_xx_m is not None:
        k_xx = h.k_xx_m
    else:                                    # T4 = the IMO rolling period
        k_xx = imo_roll_period_s(h, gm_t, T) * math.sqrt(g * gm_t) / (2 * math.pi) / math.sqrt(1 + h.a44)
    k_yy = h.k_yy_L * h.length_m
    I_xx, I_yy = m * k_xx**2, m * k_yy**2
    K3, K4, K5 = RHO_WATER * g * A_wp, RHO_WATER * g * V * gm_t, RHO_WATER * g * V * gm_l
    M3, M4, M5 = m * (1 + h.a33), I_xx * (1 + h.a44), I_yy * (1 + h.a55)
    return {
        "volume_m3": V, "draft_m": T, "waterplane_area_m2": A_wp, "kb_m": kb, "bm_t_m": bm_t, "bm_l_m": bm_l,
        "kg_m": kg, "gm_t_m": gm_t, "gm_l_m": gm_l, "k_xx_m": k_xx, "I_xx": I_xx, "I_yy": I_yy, "I_zz": I_yy,
        "T_heave_s": 2 * math.pi * math.sqrt(M3 / K3), "T_roll_s": 2 * math.pi * math.sqrt(M4 / K4),
        "T_pitch_s": 2 * math.pi * math.sqrt(M5 / K5), "T_roll_imo_s": imo_roll_period_s(h, gm_t, T),
        "C33": 2 * h.zeta3 * math.sqrt(K3 * M3), "C44": 2 * h.zeta4 * math.sqrt(K4 * M4),
        "C55": 2 * h.zeta5 * math.sqrt(K5 * M5), "sum_x2": sx2, "sum_y2": sy2,
        # B44q p|p| has the equivalent linear coefficient 8 / (3 pi) B44q w4 phi_a (Himeno 1981) at roll
        # amplitude phi_a = 10 deg and the roll natural frequency w4
        "B44q": h.zeta4_q * 2 * math.sqrt(K4 * M4) * 3 * math.pi / (8 * math.sqrt(K4 / M4) * math.radians(10.0)),
    }
