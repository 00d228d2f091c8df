"""The MuJoCo boat (``boat.xml``): hydrostatics and waves as per-step forces, and its helmsman.

Hulls (``hull``, :mod:`.hulls`): the 8 m launch (``boat.xml``: 3500 kg, 2.6 m beam, centre of mass
0.70 m above the keel), a 30 m workboat and a 100 m ship (``boat.xml`` resized).  MuJoCo has no
water; a compiled kernel (:func:`_boat_forces`, run inside the physics loop before every ``mj_step``)
applies:

* buoyancy: ``n_long x n_trans`` body-fixed vertical strips on the waterplane grid (area
  ``C_wp L B / n`` each), standing on the keel plane and ending at the deck, or at the top of the
  superstructure above them (the launch's cabin, the deckhouse, the accommodation block: buoyant
  topsides, so that the launch rights itself beyond the 51 deg where its old columns gave up); a
  strip is submerged along its axis by the depth of its foot below the wave surface over the
  cosine of the tilt and pushes up with ``rho g A s`` at the centroid of its submerged part.  Linear
  hydrostatics: ``GM = KB + BM - KG`` on the strip grid (:meth:`Boat.righting_arm_m`); natural
  periods in :mod:`.hulls`;
* waves on the strips: the Froude-Krylov pressure at the calm keel depth, ``a e^(-k T)`` (the exact
  linear vertical force on a wall-sided strip);
* heave/roll/pitch damping on the vertical velocity relative to the surface, split into its mean
  and its slopes over the wet strips, each with its own damping ratio (:mod:`.hulls`), plus a
  quadratic roll damping (bilge keels) for the workboat and the ship;
* resistance and manoeuvring forces on the velocity relative to the water
  (current plus the waves' horizontal orbital velocity at the centre of mass),
  in the hull frame: surge ``-(X_u u + X_uu u|u|)`` (top speed ~8 m/s at the
  6 kN thrust), sway ``-(Y_v v + Y_vv v|v|)`` (``Y_vv = rho C_D L T / 2`` with
  C_D = 1), yaw ``-(N_r r + N_rr r|r|)``, applied 0.3 m below the waterline
  (a turning boat heels);
* rudder: lateral force ``C_delta (u|u| + k_slip T) delta`` at the stern
  (``C_delta = rho A_r C_L_alpha / 2``, A_r = 0.15 m^2, C_L_alpha = 3 /rad; the
  propeller slipstream from momentum theory, disk 0.12 m^2, half of it on the rudder);
* wind: ``rho_air C_D A |v_a| v_a / 2`` on the relative air velocity (isotropic,
  C_D A = 6 m^2), 1 m above the centre of mass;
* mooring (option ``moored``): a horizontal spring-damper (2 kN/m, 2 kN s/m)
  from the bow to an anchor point at the initial bow position; with ``disturbances`` (not ``none``)
  instead a bow and a stern line (tension only) to bollards on a quay to port and two fenders
  (compression only) against its face (:data:`~.disturbances.BOAT_PRESETS`, docs/disturbances.md);
* disturbances (``disturbances``, ``disturbance``): wind gusts (IEC Kaimal / von Karman) through a
  fore-aft and a side drag area at the centre of pressure (replacing the isotropic wind term), wakes of
  passing craft (a Poisson process of wave packets on the strips), the engine idling (orders at its
  mount);
* waves: the components of :mod:`.waves` (regular wave and/or an irregular sea
  from the WMO sea-state code), evaluated at every column.

The thrusters are MuJoCo actuators (first-order lags); the rudder angle is a
control read by the kernel.  Added mass: free-joint armature (``boat.xml``).

Helmsman (``control_hz``, default 20 Hz) for the manoeuvre language (``helmsman = "autopilot"``: the
heading by a PID autopilot on the hull's Nomoto model with a rate-limited steering gear and a deadband,
:meth:`Boat.autopilot_gains`):

* ``hold``: speed through the water 0 (thrust), heading held (bow thruster);
  the boat drifts with the current (or stays at its mooring);
* ``accelerate`` / ``decelerate``: speed through the water (the log's speed)
  ramps linearly to ``to_speed_mps`` over ``over_s`` (PI + resistance
  feed-forward), heading held;
* ``cruise``: speed and heading held;
* ``turn``: heading reference ramping at ``rate_dps`` (rudder, yaw-damping
  feed-forward); needs >= 1 m/s and ``rate_dps <= min(15, deg(u / (2 L)))``;
* ``rotate``: from (near) rest, a yaw in place with the bow thruster at up to
  6 deg/s, ending still to within 0.05 deg/s; speed through the water held at 0.

Engine off (``engine = false``): no thrust, no rudder action: the boat drifts
with the current and the waves; only ``hold_s`` and ``cruise_s`` (both drift)
are possible.  A drifting boat starts with the current's velocity.

Physics guard (:class:`~alignlab.models.vehicles.base.GuardLimits`): capsized beyond the hull's
heel or trim limit, in the settling pre-roll too.

Limits: no roll-yaw-sway hydrodynamic coupling beyond the heel from the lateral
forces, thrust independent of the advance speed, no slamming or green water,
isotropic horizontal added mass, wave-drift forces (second order) only with ``wave_drift`` (Newman's
approximation, :func:`.waves.drift_force_n`, no drift moment), constant added masses
and damping (no radiation memory); gusts on the superstructure only with ``disturbances``.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from alignlab.models import jit
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import quat_to_dcm
from alignlab.models.vehicles import disturbances as dist
from alignlab.models.vehicles import hulls, waves
from alignlab.models.vehicles.base import (
    GuardLimits,
    MujocoVehicle,
    _hold_equalities,
    _mj_step,
    _step_controls,
    _store_state,
    quat_to_matrix_rows,
    register_forced_loop,
)
from alignlab.models.vehicles.driver import VehicleLimits, check_plan, wrap_angle_rad
from alignlab.models.vehicles.manoeuvres import Manoeuvre
from alignlab.models.vehicles.options import check_vec2

G0 = 9.80665
RHO_WATER = 1025.0            # kg/m^3, sea water
RHO_AIR = 1.225               # kg/m^3, ISA sea level

# ----------------------------------------------------------------- hull numbers
LENGTH_M, BEAM_M, KG_M = 8.0, 2.6, 0.70
C_WP = 0.8                    # waterplane coefficient of a small planing/displacement launch
N_LONG, N_TRANS = hulls.LAUNCH.n_long, hulls.LAUNCH.n_trans   # buoyancy strips of the launch
X_U, X_UU = 150.0, 80.0       # surge resistance, N s/m and N s^2/m^2
Y_V, Y_VV = 2500.0, 0.5 * RHO_WATER * 1.0 * LENGTH_M * 0.3   # sway, 0.3 m mean lateral draft
N_R, N_RR = 20000.0, 30000.0  # yaw damping, N m s and N m s^2
Z_HYDRO_M = -(KG_M - 0.205) - 0.3   # lateral hydro forces 0.3 m below the waterline (body z)
X_RUDDER_M = -4.0
C_DELTA = 0.5 * RHO_WATER * 0.15 * 3.0           # N / (m/s)^2 / rad
K_SLIP = 0.5 * 2.0 / (RHO_WATER * 0.12)          # (m/s)^2 per N of thrust
WIND_CDA_M2, Z_WIND_M = 6.0, 1.0
MOOR_K, MOOR_C = 2000.0, 2000.0
X_BOW_M = 3.5


def hull_coefficients(h: hulls.Hull, part: dict) -> dict[str, float]:
    """Resistance, manoeuvring, wind and mooring coefficients of a hull: the launch's own (the
    constants above), the others scaled from them (``hulls`` module docstring)."""
    if h.name == "launch":
        return {"X_U": X_U, "X_UU": X_UU, "Y_V": Y_V, "Y_VV": Y_VV, "N_R": N_R, "N_RR": N_RR, "Z_HYDRO": Z_HYDRO_M,
                "X_RUDDER": X_RUDDER_M, "C_DELTA": C_DELTA, "K_SLIP": K_SLIP, "WIND_CDA": WIND_CDA_M2,
                "Z_WIND": Z_WIND_M, "MOOR_K": MOOR_K, "MOOR_C": MOOR_C, "X_BOW": X_BOW_M, "THRUST": (-3000.0, 6000.0),
                "BOW": 1500.0, "ROTATE_DPS": 6.0, "GAIN": 1.0}
    mr, lr = h.mass_kg / hulls.LAUNCH.mass_kg, h.length_m / hulls.LAUNCH.length_m
    T, kg = part["draft_m"], part["kg_m"]
    xu, xuu = X_U * mr / math.sqrt(lr), X_UU * mr / lr
    thrust = xu * 8.0 + xuu * 64.0                          # top speed ~8 m/s, as the launch
    c_delta = 0.5 * RHO_WATER * h.rudder_area_m2 * 3.0
    k_slip = 1.0 / (RHO_WATER * h.prop_disk_m2)
    x_r = -0.5 * h.length_m
    # yaw damping: the design turn (radius turn_radius_L L at 5 m/s) takes half the rudder
    u = 5.0
    r = u / (h.turn_radius_L * h.length_m)
    n_r = 0.5 * abs(x_r) * c_delta * (u * u + k_slip * (xu * u + xuu * u * u)) * 0.6 / r
    rot = 6.0 / math.sqrt(lr)
    x_bow = 0.4375 * h.length_m
    a_side = h.length_m * (h.depth_m - T) + (h.super_x_m[1] - h.super_x_m[0]) * h.super_height_m
    a_front = h.beam_m * (h.depth_m - T) + 2 * h.super_half_breadth_m * h.super_height_m
    return {"X_U": xu, "X_UU": xuu, "Y_V": Y_V * mr / math.sqrt(lr), "Y_VV": 0.5 * RHO_WATER * h.length_m * T,
            "N_R": n_r, "N_RR": 0.0, "Z_HYDRO": 0.5 * T - kg, "X_RUDDER": x_r, "C_DELTA": c_delta, "K_SLIP": k_slip,
            "WIND_CDA": 0.8 * 0.5 * (a_side + a_front), "Z_WIND": h.depth_m - kg + 0.5 * h.super_height_m,
            "MOOR_K": MOOR_K * mr / lr, "MOOR_C": MOOR_C * mr / math.sqrt(lr), "X_BOW": x_bow,
            "THRUST": (-0.5 * thrust, thrust), "BOW": 2.0 * n_r * math.radians(rot) / x_bow, "ROTATE_DPS": rot,
            "GAIN": 1.0 / math.sqrt(lr)}


def hull_limits(h: hulls.Hull) -> VehicleLimits:
    """The plan limits of a hull: the launch's :attr:`Boat.LIMITS`; the others accelerate at half their
    thrust over their mass (with the added mass) and turn on ``turn_radius_L`` boat lengths."""
    part = hulls.particulars(h)
    c = hull_coefficients(h, part)
    acc = min(0.8, 0.5 * c["THRUST"][1] / (h.mass_kg * (1 + h.a_horiz)))
    return dataclasses.replace(Boat.LIMITS, noun=f"the {h.name}", max_accel_mps2=round(acc, 3),
                               max_decel_mps2=round(acc, 3), min_turn_radius_m=h.turn_radius_L * h.length_m,
                               max_yaw_rate_dps=round(15.0 / math.sqrt(h.length_m / 8.0), 2),
                               turn_radius_why=f"a turning circle of {h.turn_radius_L:g} lengths: the rudder")

# parameter vector of the kernel
(P_RHOG, P_NPTS, P_AREA, P_DMAX, P_CDAMP, P_CURX, P_CURY, P_XU, P_XUU, P_YV, P_YVV, P_NR, P_NRR, P_XR, P_CDELTA,
 P_KSLIP, P_ZH, P_WINDX, P_WINDY, P_WINDK, P_ZW, P_MOORED, P_ANCHX, P_ANCHY, P_MK, P_MC, P_XBOW, P_IRUD, P_ITHR,
 P_NL, P_NT, P_DX, P_DY, P_Z0, P_K3, P_K4, P_K5, P_FADE, P_B44Q, P_DIST, P_DRIFT) = range(41)
#: then, per strip (n of them): wave elevation, its rate, the strip's height (keel to its top), and
#: scratch (wet weight, foot offset x, y)
P_SCR = 41
#: the disturbance block (``disturbances`` != none; :mod:`.disturbances`) starts at P[int(P[P_DIST])] (0: none):
#: mooring on, lines (hull point body xyz, bollard world xyz, L0, k, c, T0), fenders (hull point body xyz, k, c),
#: the quay (normal N/W pointing to the boat, face offset), wind (0.5 rho C_X A_front, 0.5 rho C_Y A_side,
#: centre of pressure x, z), engine (on, rpm, F2, T2, direction xyz, mount xyz, crank phase, dt), draft
B_MOOR, B_LINES, B_FEND, B_QUAY, B_WIND, B_ENG, B_DRAFT, B_SIZE = 0, 1, 21, 31, 34, 38, 50, 51
N_LINES, N_FENDERS = 2, 2
#: per-step inputs with disturbances: wind (world N, W, m/s), the crew's roll and pitch torque (body, N m), then
#: the wake slots (disturbances.WAKE_COLS each); with the second-order wave drift (P[P_DRIFT] != 0) its force
#: (world N, W, N) in the last two columns
X_CREW, X_WAKE = 2, 4


@jit.njit(nogil=True, cache=True)
def _boat_forces(t, qpos, qvel, ctrl, P, W, x, xfrc):  # pragma: no cover - compiled
    """Buoyancy, damping, hydrodynamics, rudder, wind and mooring on the hull (body 1)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix_rows(qpos[3], qpos[4], qpos[5], qpos[6])
    px, py, pz = qpos[0], qpos[1], qpos[2]
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    wx, wy, wz = qvel[3], qvel[4], qvel[5]            # body frame
    fx = fy = fz = 0.0
    tx = ty = tz = 0.0
    nw = W.shape[0]
    area, fade, rhog = P[P_AREA], P[P_FADE], P[P_RHOG]
    nl, nt = int(P[P_NL]), int(P[P_NT])
    dx, dy, z0 = P[P_DX], P[P_DY], P[P_Z0]
    x0, y0 = -0.5 * (nl - 1) * dx, -0.5 * (nt - 1) * dy
    npt = nl * nt
    for i in range(2 * npt):
        P[P_SCR + i] = 0.0
    # wave elevation and its rate at every column foot.  Long-crested waves: the phase at the
    # foot b = (x0 + a dx, y0 + c dy, z0) (hull frame) is theta_CoM + k (d . R b), so
    # exp(i theta) = E0 Ex^a Ey^c: three sin/cos pairs per component instead of one per column.
    ux, uy = P[P_CURX], P[P_CURY]
    for j in range(nw):
        amp, k, om, dn, dw = W[j, 0], W[j, 1], W[j, 2], W[j, 3], W[j, 4]
        th0 = k * (dn * px + dw * py) - om * t + W[j, 5]
        al = dn * r00 + dw * r10
        be = dn * r01 + dw * r11
        ga = dn * r02 + dw * r12
        c0 = math.cos(th0)
        s = amp * om * c0                                 # horizontal orbital velocity at the surface
        ux += s * dn
        uy += s * dw
        amp *= W[j, 6]                                    # Froude-Krylov at the keel: a e^(-k T)
        th = th0 + k * (x0 * al + y0 * be + z0 * ga)
        er, ei = math.cos(th), math.sin(th)
        xr, xi = math.cos(k * dx * al), math.sin(k * dx * al)
        yr, yi = math.cos(k * dy * be), math.sin(k * dy * be)
        n = 0
        for _a in range(nl):
            pr, pi = er, ei
            for _c in range(nt):
                P[P_SCR + n] += amp * pr
                P[P_SCR + npt + n] += amp * om * pi
                n += 1
                pr, pi = pr * yr - pi * yi, pr * yi + pi * yr
            er, ei = er * xr - ei * xi, er * xi + ei * xr
    D = int(P[P_DIST])
    if D != 0:
        # wake packets of passing craft (x: amplitude with its envelope, k, omega, direction, phase per slot)
        for s0 in range(X_WAKE, x.shape[0] - (2 if P[P_DRIFT] != 0.0 else 0), 6):
            amp = x[s0]
            if amp == 0.0:
                continue
            k, om, dn, dw = x[s0 + 1], x[s0 + 2], x[s0 + 3], x[s0 + 4]
            th0 = k * (dn * px + dw * py) - om * t + x[s0 + 5]
            al = dn * r00 + dw * r10
            be = dn * r01 + dw * r11
            ga = dn * r02 + dw * r12
            s = amp * om * math.cos(th0)
            ux += s * dn
            uy += s * dw
            amp *= math.exp(-k * P[D + B_DRAFT])
            th = th0 + k * (x0 * al + y0 * be + z0 * ga)
            er, ei = math.cos(th), math.sin(th)
            xr, xi = math.cos(k * dx * al), math.sin(k * dx * al)
            yr, yi = math.cos(k * dy * be), math.sin(k * dy * be)
            n = 0
            for _a in range(nl):
                pr, pi = er, ei
                for _c in range(nt):
                    P[P_SCR + n] += amp * pr
                    P[P_SCR + npt + n] += amp * om * pi
                    n += 1
                    pr, pi = pr * yr - pi * yi, pr * yi + pi * yr
                er, ei = er * xr - ei * xi, er * xi + ei * xr
    # buoyancy: body-fixed vertical strips from the keel plane up to the deck / superstructure top,
    # each submerged along its axis by (depth of its foot) / cos(tilt), pushing up at the centroid of
    # its submerged part; damping on the relative vertical velocity, split into its heave, roll and
    # pitch parts (mean and slopes over the wet strips), each with its own coefficient
    ezx, ezy, ezz = r02, r12, r22                         # the body z axis in the world
    cz_tilt = max(ezz, 0.1)
    s1 = sx = sy = n1 = nx = ny = 0.0
    n = 0
    for a in range(nl):
        bx = x0 + a * dx
        for c in range(nt):
            by = y0 + c * dy
            bz = z0
            ox = r00 * bx + r01 * by + r02 * bz          # strip foot relative to the CoM, world
            oy = r10 * bx + r11 * by + r12 * bz
            oz = r20 * bx + r21 * by + r22 * bz
            eta, etadot = P[P_SCR + n], P[P_SCR + npt + n]
            hgt = P[P_SCR + 2 * npt + n]
            d = eta - (pz + oz)
            wt = 0.0
            if d > 0.0:
                sub = min(d / cz_tilt, hgt)               # submerged length along the strip
                f = rhog * area * sub
                fz += f                                   # vertical: its moment is set by the centroid
                tx += (oy + 0.5 * sub * ezy) * f
                ty -= (ox + 0.5 * sub * ezx) * f
                # vertical velocity of the foot relative to the surface: v + R (w x b) - d eta/dt
                cx = wy * bz - wz * by
                cy = wz * bx - wx * bz
                cz = wx * by - wy * bx
                rel = vz + r20 * cx + r21 * cy + r22 * cz - etadot
                wt = min(1.0, d / fade)                   # fades in over the first cm: no jump at the surface
                s1 += wt * rel
                sx += wt * bx * rel
                sy += wt * by * rel
                n1 += wt
                nx += wt * bx * bx
                ny += wt * by * by
            P[P_SCR + 3 * npt + n] = wt
            P[P_SCR + 4 * npt + n] = ox
            P[P_SCR + 5 * npt + n] = oy
            n += 1
    if n1 > 0.0:
        mean = s1 / n1
        slx = sx / nx if nx > 0.0 else 0.0
        sly = sy / ny if ny > 0.0 else 0.0
        k3, k4, k5 = P[P_K3], P[P_K4], P[P_K5]
        n = 0
        for a in range(nl):
            bx = x0 + a * dx
            for c in range(nt):
                by = y0 + c * dy
                wt = P[P_SCR + 3 * npt + n]
                if wt > 0.0:
                    f = -wt * (k3 * mean + k5 * slx * bx + k4 * sly * by)
                    fz += f
                    tx += P[P_SCR + 5 * npt + n] * f
                    ty -= P[P_SCR + 4 * npt + n] * f
                n += 1
    # quadratic (viscous, bilge-keel) roll damping about the body x axis
    mq = -P[P_B44Q] * wx * abs(wx)
    tx += r00 * mq
    ty += r10 * mq
    tz += r20 * mq
    # velocity relative to the water (current + orbital velocity at the CoM)
    rx, ry, rz = vx - ux, vy - uy, vz
    ub = r00 * rx + r10 * ry + r20 * rz                   # relative velocity in the hull frame
    vb = r01 * rx + r11 * ry + r21 * rz
    thrust = ctrl[int(P[P_ITHR])]
    delta = ctrl[int(P[P_IRUD])]
    Xb = -(P[P_XU] * ub + P[P_XUU] * ub * abs(ub))
    Yb = -(P[P_YV] * vb + P[P_YVV] * vb * abs(vb))
    Yr = P[P_CDELTA] * (ub * abs(ub) + P[P_KSLIP] * max(thrust, 0.0)) * delta
    Nb = -(P[P_NR] * wz + P[P_NRR] * wz * abs(wz))
    # hull force at (0, 0, zh), rudder force at (xr, 0, zh), yaw damping moment about body z (body frame)
    zh, xr = P[P_ZH], P[P_XR]
    Fb0, Fb1 = Xb, Yb + Yr
    Mb0 = -zh * Fb1
    Mb1 = zh * Fb0
    Mb2 = xr * Yr + Nb
    fx += r00 * Fb0 + r01 * Fb1
    fy += r10 * Fb0 + r11 * Fb1
    fz += r20 * Fb0 + r21 * Fb1
    tx += r00 * Mb0 + r01 * Mb1 + r02 * Mb2
    ty += r10 * Mb0 + r11 * Mb1 + r12 * Mb2
    tz += r20 * Mb0 + r21 * Mb1 + r22 * Mb2
    # wind on the relative air velocity, 1 m above the CoM (body z)
    ax, ay = P[P_WINDX] - vx, P[P_WINDY] - vy
    sa = math.sqrt(ax * ax + ay * ay) * P[P_WINDK]
    if sa > 0.0:
        Fx, Fy = sa * ax, sa * ay
        zx, zy, zz = r02 * P[P_ZW], r12 * P[P_ZW], r22 * P[P_ZW]
        fx += Fx
        fy += Fy
        tx += -zz * Fy
        ty += zz * Fx
        tz += zx * Fy - zy * Fx
    # mooring: bow to anchor, horizontal spring-damper
    if P[P_MOORED] != 0.0:
        xb = P[P_XBOW]
        bx, by = px + r00 * xb, py + r10 * xb
        bz = r20 * xb
        vbx = vx + r01 * (wz * xb) + r02 * (-wy * xb)
        vby = vy + r11 * (wz * xb) + r12 * (-wy * xb)
        Fx = -P[P_MK] * (bx - P[P_ANCHX]) - P[P_MC] * vbx
        Fy = -P[P_MK] * (by - P[P_ANCHY]) - P[P_MC] * vby
        ox, oy = r00 * xb, r10 * xb
        fx += Fx
        fy += Fy
        tx += -bz * Fy
        ty += bz * Fx
        tz += ox * Fy - oy * Fx
    if D != 0:
        # wind relative to the hull through the fore-aft and side drag areas, at the centre of pressure
        ax, ay, az = x[0] - vx, x[1] - vy, -vz
        u = r00 * ax + r10 * ay + r20 * az
        v = r01 * ax + r11 * ay + r21 * az
        Fu = P[D + B_WIND] * abs(u) * u
        Fv = P[D + B_WIND + 1] * abs(v) * v
        cx, cz = P[D + B_WIND + 2], P[D + B_WIND + 3]
        Fw = 0.0
        Mx, My, Mz = -cz * Fv + x[X_CREW], cz * Fu + x[X_CREW + 1], cx * Fv
        # the engine idling: orders of the crank speed at the mount (body frame), and the roll torque
        E = D + B_ENG
        if P[E] != 0.0:
            ph = P[E + 10] + 2.0 * math.pi * P[E + 1] / 60.0 * P[E + 11]
            if ph > 4.0 * math.pi:
                ph -= 4.0 * math.pi
            P[E + 10] = ph
            # orders 0.5, 1, 2, 3, 4 (disturbances.ENGINE_ORDERS, the car's phases 0.3, 1.1, 0, 2.0, 0.6):
            # sin(k h + a) from the powers of e^(i h), h = ph / 2, with two transcendental calls
            c1, s1 = math.cos(0.5 * ph), math.sin(0.5 * ph)
            c2, s2 = c1 * c1 - s1 * s1, 2.0 * c1 * s1
            c4, s4 = c2 * c2 - s2 * s2, 2.0 * c2 * s2
            c6, s6 = c4 * c2 - s4 * s2, s4 * c2 + c4 * s2
            c8, s8 = c4 * c4 - s4 * s4, 2.0 * c4 * s4
            o = (0.05 * (s1 * 0.955336489125606 + c1 * 0.29552020666133955)
                 + 0.4 * (s2 * 0.4535961214255773 + c2 * 0.8912073600614354) + s4
                 + 0.3 * (s6 * -0.4161468365471424 + c6 * 0.9092974268256817)
                 + 0.25 * (s8 * 0.8253356149096783 + c8 * 0.5646424733950354))
            f2 = P[E + 2] * o
            ex, ey, ez = P[E + 4] * f2, P[E + 5] * f2, P[E + 6] * f2
            mx, my, mz = P[E + 7], P[E + 8], P[E + 9]
            Fu += ex
            Fv += ey
            Fw += ez
            Mx += my * ez - mz * ey + P[E + 3] * o
            My += mz * ex - mx * ez
            Mz += mx * ey - my * ex
        fx += r00 * Fu + r01 * Fv + r02 * Fw
        fy += r10 * Fu + r11 * Fv + r12 * Fw
        fz += r20 * Fu + r21 * Fv + r22 * Fw
        tx += r00 * Mx + r01 * My + r02 * Mz
        ty += r10 * Mx + r11 * My + r12 * Mz
        tz += r20 * Mx + r21 * My + r22 * Mz
        if P[D + B_MOOR] != 0.0:
            # lines: tension-only spring-dampers from the hull points to the bollards
            for i in range(N_LINES):
                L = D + B_LINES + 10 * i
                bx, by, bz = P[L], P[L + 1], P[L + 2]
                ox = r00 * bx + r01 * by + r02 * bz
                oy = r10 * bx + r11 * by + r12 * bz
                oz = r20 * bx + r21 * by + r22 * bz
                cwx, cwy, cwz = wy * bz - wz * by, wz * bx - wx * bz, wx * by - wy * bx
                pvx = vx + r00 * cwx + r01 * cwy + r02 * cwz
                pvy = vy + r10 * cwx + r11 * cwy + r12 * cwz
                pvz = vz + r20 * cwx + r21 * cwy + r22 * cwz
                ddx, ddy, ddz = P[L + 3] - (px + ox), P[L + 4] - (py + oy), P[L + 5] - (pz + oz)
                ln = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
                ddx, ddy, ddz = ddx / ln, ddy / ln, ddz / ln
                ten = P[L + 9] + P[L + 7] * (ln - P[L + 6]) - P[L + 8] * (ddx * pvx + ddy * pvy + ddz * pvz)
                if ten > 0.0:
                    Fx, Fy, Fz = ten * ddx, ten * ddy, ten * ddz
                    fx += Fx
                    fy += Fy
                    fz += Fz
                    tx += oy * Fz - oz * Fy
                    ty += oz * Fx - ox * Fz
                    tz += ox * Fy - oy * Fx
            # fenders: compression-only spring-dampers between the hull points and the quay face
            qnx, qny, qd = P[D + B_QUAY], P[D + B_QUAY + 1], P[D + B_QUAY + 2]
            for i in range(N_FENDERS):
                L = D + B_FEND + 5 * i
                bx, by, bz = P[L], P[L + 1], P[L + 2]
                ox = r00 * bx + r01 * by + r02 * bz
                oy = r10 * bx + r11 * by + r12 * bz
                oz = r20 * bx + r21 * by + r22 * bz
                comp = qd - (qnx * (px + ox) + qny * (py + oy))
                if comp > 0.0:
                    cwx, cwy, cwz = wy * bz - wz * by, wz * bx - wx * bz, wx * by - wy * bx
                    pvx = vx + r00 * cwx + r01 * cwy + r02 * cwz
                    pvy = vy + r10 * cwx + r11 * cwy + r12 * cwz
                    f = P[L + 3] * comp - P[L + 4] * (qnx * pvx + qny * pvy)
                    if f > 0.0:
                        Fx, Fy = f * qnx, f * qny
                        fx += Fx
                        fy += Fy
                        tx += -oz * Fy
                        ty += oz * Fx
                        tz += ox * Fy - oy * Fx
    if P[P_DRIFT] != 0.0:                              # second-order wave drift (Newman), at the CoM
        fx += x[x.shape[0] - 2]
        fy += x[x.shape[0] - 1]
    xfrc[1, 0] = fx
    xfrc[1, 1] = fy
    xfrc[1, 2] = fz
    xfrc[1, 3] = tx
    xfrc[1, 4] = ty
    xfrc[1, 5] = tz



@jit.njit(nogil=True, cache=True)
def _run_boat(m_addr, d_addr, U, u, ctrl, eq_active, qpos, qvel, xfrc, out, t0, dt, P, W, X):  # pragma: no cover
    """:func:`~alignlab.models.vehicles.base._run_steps_forced` with :func:`_boat_forces` (cached on disk)."""
    _hold_equalities(u, eq_active)
    for t in range(U.shape[0]):
        _step_controls(U, t, u, ctrl)
        _boat_forces(t0 + t * dt, qpos, qvel, ctrl, P, W, X[t], xfrc)
        _mj_step(m_addr, d_addr)
        _store_state(out, t, qpos, qvel)


register_forced_loop(_boat_forces, _run_boat)


def hull_sensor_sites(h: hulls.Hull, part: dict) -> dict[str, list[float]]:
    """The sensor sites of a resized hull (body FLU from the CoM, m): the IMU low amidships, the GNSS antenna
    on the mast above the superstructure, the dual antennas and the magnetometer on its roof, the DVL on the
    keel (the launch keeps ``boat.xml``'s)."""
    D, kg = h.depth_m, part["kg_m"]
    x0, x1 = h.super_x_m
    top = D - kg + h.super_height_m
    return {"imu": [h.imu_x_m, 0.0, 0.3 * D - kg], "gnss": [(x0 + x1) / 2, 0.0, top + h.mast_m],
            "antenna1": [(x0 + x1) / 2 + 2.0, 0.0, top + 0.5], "antenna2": [(x0 + x1) / 2 - 2.0, 0.0, top + 0.5],
            "magnetometer": [(x0 + x1) / 2, 0.0, top + 1.0], "dvl": [h.imu_x_m, 0.0, -kg]}


class Boat(MujocoVehicle):
    """A boat (the 8 m launch, a 30 m workboat or a 100 m ship) on the sea executing a manoeuvre plan.

    Parameters
    ----------
    manoeuvres : list of Manoeuvre -- the plan (validated here: ConfigError).
    heading_deg : float, deg -- initial heading (clockwise from North).
    engine : bool -- engine available; False: drifting (only ``hold_s`` / ``cruise_s``).
    current_nw_mps : (2,) m/s -- current (water velocity over ground), North and West.
    sea_state : int -- WMO sea-state code 0-9 (irregular sea, see :mod:`.waves`).
    wave_spectrum : ``pierson-moskowitz`` | ``jonswap``.
    wave_period_s : float or None, s -- peak period of the sea (default: fully developed, ``5 sqrt(Hs)``).
    wave_from_deg : float, deg -- direction the waves come from (clockwise from North).
    wave_height_m, regular_period_s : float -- an additional regular wave (height 0 = none).
    wind_nw_mps : (2,) m/s -- wind velocity over ground, North and West.
    moored : bool -- held at the bow by a mooring (spring-damper to the initial bow position).
    hull : ``launch`` | ``workboat`` | ``ship`` -- the vessel (:mod:`.hulls`).
    wave_spreading_s : float -- cos-2s directional spreading of the irregular sea (0: long-crested).
    physics_hz, control_hz : float, Hz.
    gravity_mps2 : float, m/s^2.
    settle_s : float, s -- pre-roll before t = 0 (waves, steady heel under air and water drag, mooring):
        a transient heel of 1e-4 rad left in the window would read as a gyro bias of Earth-rate size.
    rng : numpy Generator or None -- draws the wave frequencies and phases; the disturbances spawn their own
        generators from its seed sequence (:func:`~.disturbances.named_rng`).
    disturbances : ``none`` | ``calm`` | ``typical`` | ``harsh`` -- the preset of :data:`~.disturbances.BOAT_PRESETS`.
    disturbance : dict or None -- ``[vehicle.disturbance]``: figures overriding the preset's.
    """

    kind = "boat"
    main_body = "hull"
    site_names = ("imu", "gnss", "antenna1", "antenna2", "magnetometer", "dvl")
    _force_fn = _boat_forces

    #: plan limits: 7 m/s (13.6 kn, below the ~8 m/s top speed at full thrust); 0.8 m/s^2 (thrust
    #: 6 kN / (3500 kg + added mass), minus resistance); turns from 1 m/s (a rudder needs flow), on
    #: a circle of at least 2 boat lengths, at most 15 deg/s
    #: physics guard (base.GuardLimits): heeled past 60 deg or trimmed past 30 deg: capsized (the
    #: launch's righting arm is gone well before; ISO 12217-1 asks 60 deg+ range of stability of the
    #: open boats it covers)
    GUARD = GuardLimits(max_roll_deg=60.0, max_pitch_deg=30.0, tilt_cause="capsized")
    LIMITS = VehicleLimits(
        noun="the boat", max_speed_mps=7.0, max_accel_mps2=0.8, max_decel_mps2=0.8, min_turn_speed_mps=1.0,
        min_turn_radius_m=2.0 * LENGTH_M, max_yaw_rate_dps=15.0,
        min_turn_speed_why="a rudder needs flow through the water",
        turn_radius_why="a turning circle of 2 boat lengths: the rudder", yaw_rate_why="the rudder",
        rotate_how="in place, with the bow thruster,")
    #: the limits with the engine off: a drifting boat
    DRIFTING = dataclasses.replace(LIMITS, manoeuvres=("hold", "cruise"),
                                   refusal="the boat's engine is off (vehicle.engine = false)")
    OPTION_RANGES = {**MujocoVehicle.OPTION_RANGES, "wave_from_deg": (-360, 360), "wave_height_m": (0, 10),
                     "regular_period_s": (1, 30), "settle_s": (0, 600),
                     "wave_spreading_s": (0, 100)}
    STOP_DECEL_MPS2 = 0.5         # a hold while moving: speed through the water ramps down
    ROTATE_RATE_DPS = 6.0         # bow thruster: 1.5 kN x 3.5 m against the yaw damping
    #: irregular-sea components: 24 random frequencies in [0.5, 4] omega_p (cost ~1 us per physics step)
    N_WAVE_COMPONENTS = 24
    ROTATE_SETTLE_MAX_S = 30.0    # a rotate ends at the latest this long after its reference stopped
    KP_SPEED, KI_SPEED = 0.5, 0.05      # 1/s, 1/s^2
    K_HEADING = 0.5                     # 1/s
    K_RATE = 2.0                        # 1/s (yaw-rate loop)

    def __init__(self, manoeuvres: list[Manoeuvre], *, heading_deg: float = 0.0, engine: bool = True,
                 current_nw_mps=(0.0, 0.0), sea_state: int = 0, wave_spectrum: str = "pierson-moskowitz",
                 wave_period_s: float | None = None, wave_from_deg: float = 45.0, wave_height_m: float = 0.0,
                 regular_period_s: float = 5.0, wind_nw_mps=(0.0, 0.0), moored: bool = False,
                 hull: str = "launch", wave_spreading_s: float = 10.0, helmsman: str = "ideal",
                 autopilot_deadband_deg: float = 0.5, rudder_rate_dps: float = 2.32, wave_drift: bool = False,
                 physics_hz: float = 1000.0, control_hz: float = 20.0, gravity_mps2: float = G0,
                 settle_s: float = 30.0, rng: np.random.Generator | None = None, solver: dict | None = None,
                 disturbances: str = "none", disturbance: dict | None = None):
        cur = check_vec2(current_nw_mps, "vehicle.current_nw_mps", 5.0)
        self.disturbance_figures = dist.preset_figures(dist.BOAT_PRESETS, disturbances, disturbance)
        self.disturbances = disturbances
        self._disturbed = disturbances != "none" or any(v is not None for v in (disturbance or {}).values())
        wind = check_vec2(wind_nw_mps, "vehicle.wind_nw_mps", 40.0)
        hs = waves.sea_state_hs_m(sea_state)
        self._check_ranges(heading_deg=heading_deg, wave_from_deg=wave_from_deg, wave_height_m=wave_height_m,
                           regular_period_s=regular_period_s, gravity_mps2=gravity_mps2, settle_s=settle_s,
                           wave_spreading_s=wave_spreading_s)
        if wave_period_s is not None and not (isinstance(wave_period_s, (int, float)) and 1 <= wave_period_s <= 30):
            raise ConfigError(f"vehicle.wave_period_s must be in [1, 30], got {wave_period_s!r}",
                              key="vehicle.wave_period_s")
        self.hull = self.check_hull(hull)
        if helmsman not in ("ideal", "autopilot"):
            raise ConfigError(f"vehicle.helmsman must be 'ideal' or 'autopilot', got {helmsman!r}", key="vehicle.helmsman")
        self.helmsman = helmsman
        self.wave_drift = bool(wave_drift)
        self.autopilot_deadband_rad = math.radians(float(autopilot_deadband_deg))
        self.rudder_rate_rps = math.radians(float(rudder_rate_dps))
        h = hulls.HULLS[self.hull]
        self.particulars = part = hulls.particulars(h, gravity_mps2)
        self._c = c = hull_coefficients(h, part)
        self.GUARD = GuardLimits(max_roll_deg=h.max_roll_deg, max_pitch_deg=h.max_pitch_deg, tilt_cause="capsized")
        self.length_m, self.kg_m = h.length_m, part["kg_m"]
        self.heading0_rad = math.radians(heading_deg)
        self.engine = bool(engine)
        self.engine_on = self.engine
        self.current_nw_mps = cur
        self.wind_nw_mps = wind
        self.sea_state = int(sea_state)
        self.moored = bool(moored)
        self.limits = self.plan_limits(engine=self.engine, hull=self.hull)
        check_plan(list(manoeuvres), self.limits)
        gain = c["GAIN"]
        self.K_HEADING, self.K_RATE = Boat.K_HEADING * gain, Boat.K_RATE * gain
        self.ROTATE_RATE_DPS = c["ROTATE_DPS"]
        self.STOP_DECEL_MPS2 = min(Boat.STOP_DECEL_MPS2, self.limits.max_decel_mps2)

        # waves: components down to twice the strip spacing (what the strips resolve)
        self.hs_m = hs
        self.tp_s = float(wave_period_s) if wave_period_s is not None else (waves.peak_period_s(hs) if hs else 0.0)
        spacing = h.length_m / h.n_long
        comps = [waves.irregular_sea(hs, self.tp_s, wave_from_deg, rng, spectrum=wave_spectrum,
                                     n_components=self.N_WAVE_COMPONENTS, min_wavelength_m=2.0 * spacing,
                                     g=gravity_mps2, spreading_s=wave_spreading_s) if hs > 0 else np.zeros((0, 6)),
                 waves.regular_wave(wave_height_m, regular_period_s, wave_from_deg, g=gravity_mps2)]
        self.wave_components = np.concatenate(comps)

        spec = self._load_spec(gravity_mps2, solver)
        if h.name != "launch":
            self._scale_spec(spec, h, part)
        model = spec.compile()
        self._init_sim(model, manoeuvres, physics_hz, control_hz)
        m = model
        self.mass_kg = float(m.body_mass[1])
        I = np.array(m.body_inertia[1], dtype=float)
        dof = m.jnt_dofadr[0]
        # added mass as armature: surge/sway (world axes: one value), heave, roll, pitch, yaw
        ah = h.a_horiz * self.mass_kg
        m.dof_armature[dof:dof + 6] = [ah, ah, h.a33 * self.mass_kg, h.a44 * I[0], h.a55 * I[1], h.a55 * I[2]]
        mujoco.mj_setConst(m, self.data)             # MuJoCo caches the mass matrix constants at compile
        self._m_eff = (1 + h.a_horiz) * self.mass_kg
        self._Iz_eff = (1 + h.a55) * float(I[2])
        self._a_thr = m.actuator("thruster").id
        self._a_bow = m.actuator("bow_thruster").id
        self._a_rud = m.actuator("rudder").id
        self.thrust_range_n = tuple(m.actuator_ctrlrange[self._a_thr])
        self.bow_range_n = tuple(m.actuator_ctrlrange[self._a_bow])
        self.rudder_max_rad = float(m.actuator_ctrlrange[self._a_rud][1])

        # kernel parameters
        npt = h.n_long * h.n_trans
        self.waterplane_area_m2 = part["waterplane_area_m2"]
        self.draft_m = self.mass_kg / (RHO_WATER * self.waterplane_area_m2)
        P = np.zeros(P_SCR + 6 * npt)
        P[P_RHOG] = RHO_WATER * gravity_mps2
        P[P_NPTS] = npt
        P[P_AREA] = self.waterplane_area_m2 / npt
        P[P_CURX], P[P_CURY] = cur
        P[[P_XU, P_XUU, P_YV, P_YVV, P_NR, P_NRR]] = c["X_U"], c["X_UU"], c["Y_V"], c["Y_VV"], c["N_R"], c["N_RR"]
        P[P_XR], P[P_CDELTA], P[P_KSLIP], P[P_ZH] = c["X_RUDDER"], c["C_DELTA"], c["K_SLIP"], c["Z_HYDRO"]
        P[P_WINDX], P[P_WINDY] = wind
        P[P_WINDK] = 0.5 * RHO_AIR * c["WIND_CDA"]
        P[P_ZW] = c["Z_WIND"]
        P[P_MK], P[P_MC], P[P_XBOW] = c["MOOR_K"], c["MOOR_C"], c["X_BOW"]
        P[P_IRUD], P[P_ITHR] = self._a_rud, self._a_thr
        # strip feet: cell centres of the n_long x n_trans waterplane grid, on the keel plane
        P[P_NL], P[P_NT] = h.n_long, h.n_trans
        P[P_DX], P[P_DY], P[P_Z0] = h.length_m / h.n_long, h.beam_m / h.n_trans, -self.kg_m
        # damping: heave (on the mean), roll and pitch (on the slopes) of the relative velocity
        P[P_K3] = part["C33"] / npt
        P[P_K4] = part["C44"] / part["sum_y2"]
        P[P_K5] = part["C55"] / part["sum_x2"]
        P[P_FADE] = 0.25 * part["draft_m"]
        P[P_B44Q] = part["B44q"]
        xs, ys = hulls.strip_offsets(h)
        x_lo, x_hi = h.super_x_m
        P[P_SCR + 2 * npt:P_SCR + 3 * npt] = [
            h.depth_m + (h.super_height_m if x_lo <= x <= x_hi and abs(y) <= h.super_half_breadth_m else 0.0)
            for x in xs for y in ys]
        self._P = P
        # the kernel's components: plus the Froude-Krylov pressure factor at the calm-water keel depth,
        # e^(-k T): the wave pressure on the flat bottom of a wall-sided strip (its sides carry no
        # vertical force), i.e. the exact linear vertical Froude-Krylov force on the strips
        wc = self.wave_components
        self._W = np.column_stack([wc, np.exp(-wc[:, 1] * self.draft_m)]) if len(wc) else np.zeros((0, 7))

        # initial state: calm-water equilibrium (exact): adrift, the drift of the current and the wind; under
        # power, the steady state of the helmsman's hold (zero speed through the water, the wind's leeway)
        d = self.data
        d.qpos[:3] = [0.0, 0.0, self.kg_m - self.draft_m]
        half = -0.5 * self.heading0_rad                  # yaw about Up = -heading
        d.qpos[3:7] = [math.cos(half), 0.0, 0.0, math.sin(half)]
        d.qvel[:] = 0.0
        held = self.engine and not self.moored
        if held:
            d.qvel[:2], thrust0 = self._held_velocity()
            lo, hi = self.thrust_range_n
            self._u[self._a_thr] = min(hi, max(lo, thrust0))
        else:
            d.qvel[:2] = self._drift_velocity()
        bow = d.qpos[:2] + c["X_BOW"] * np.array([math.cos(half * 2), math.sin(half * 2)])
        P[P_ANCHX], P[P_ANCHY] = bow
        P[P_MOORED] = 1.0 if self.moored else 0.0
        if self.moored:
            d.qvel[:] = 0.0
        if self._disturbed:
            self._init_disturbances(h, part, rng, gravity_mps2)
        mujoco.mj_forward(m, d)
        self._capture_state()
        # pre-roll: t = 0 starts in the steady state (waves; the heel from wind and drag; the mooring)
        if settle_s > 0:
            n = int(round(settle_s * self.physics_hz))
            S = np.empty((n, self._nstate))
            self._run(np.zeros((n, self._nctrl)), S, -n, self._force_inputs(-n, n))
            self.guard(S, (np.arange(n) + 1 - n) * self.physics_dt)   # the pre-roll too (t < 0)
            self._capture_state()

        # helmsman state (the plan's own state is in self._schedule)
        self._dtc = self._ctrl_every * self.physics_dt
        self._psi_u = self._schedule.psi_cmd = self._measure(self._state)[1]
        self._integral = (min(2.0, max(-2.0, float(self._u[self._a_thr]) / (self._m_eff * self.KI_SPEED)))
                          if held else 0.0)
        self._ap_integral = 0.0                     # the autopilot's heading-error integral (rad s)
        self._beam_m = h.beam_m
        if self.wave_drift and len(self.wave_components):
            self._P[P_DRIFT] = 1.0                  # after the settling pre-roll: the drift force from t = 0
        self._rudder = 0.0                          # the rudder's angle (rad, the steering gear's state)
        self._schedule.start(0)

    # ------------------------------------------------------------ disturbances
    def _init_disturbances(self, h: hulls.Hull, part: dict, rng: np.random.Generator | None, g: float) -> None:
        """The disturbance block of the kernel (:data:`B_SIZE` after the strips, :mod:`.disturbances`), the
        wake schedule and the gust record."""
        fig = self.disturbance_figures
        mr, lr = self.mass_kg / hulls.LAUNCH.mass_kg, h.length_m / hulls.LAUNCH.length_m
        Bk = np.zeros(B_SIZE)
        psi = self.heading0_rad
        ex, ey = np.array([math.cos(psi), -math.sin(psi)]), np.array([math.sin(psi), math.cos(psi)])  # hull x, y (N, W)
        q = self.data.qpos
        T, kg, B = part["draft_m"], part["kg_m"], h.beam_m
        if self.moored:
            self._P[P_MOORED] = 0.0                     # the lines and fenders replace the bow spring
            Bk[B_MOOR] = 1.0
            a = math.radians(float(fig["line_angle_deg"]))
            Lm, zl = float(fig["line_length_m"]) * lr, float(fig["line_height_m"]) * lr
            xb = self._c["X_BOW"]
            for i, sgn in enumerate((1.0, -1.0)):      # bow line leads forward, stern line aft, both to port
                b = np.array([sgn * xb, 0.0, zl])          # stem and transom cleats, on the centreline
                p = q[:2] + b[0] * ex + b[1] * ey
                bol = p + Lm * (sgn * math.cos(a) * ex + math.sin(a) * ey)
                Bk[B_LINES + 10 * i:B_LINES + 10 * i + 10] = (
                    *b, *bol, q[2] + zl, Lm, fig["line_stiffness_npm"] * mr, fig["line_damping_nspm"] * mr,
                    fig["line_pretension_n"] * mr)
            xf = float(fig["fender_x_m"]) * lr
            yf = 0.5 * B + 0.2 * lr                     # the fenders' outer face (200 mm fenders)
            for i, sgn in enumerate((1.0, -1.0)):
                Bk[B_FEND + 5 * i:B_FEND + 5 * i + 5] = (sgn * xf, yf, 0.0, fig["fender_stiffness_npm"] * mr,
                                                         fig["fender_damping_nspm"] * mr)
            n = -ey                                      # the quay face: its normal points from it to the boat
            Bk[B_QUAY:B_QUAY + 3] = (*n, float(n @ (q[:2] + yf * ey)))
        # wind: drag areas of the hull above the water and the superstructure, centre of pressure (centroid)
        x0, x1 = h.super_x_m
        a_hull, a_sup = h.length_m * (h.depth_m - T), (x1 - x0) * h.super_height_m
        a_front = B * (h.depth_m - T) + 2 * h.super_half_breadth_m * h.super_height_m
        z_wl = T - kg                                    # waterline, body z
        z_cp = (a_hull * (z_wl + 0.5 * (h.depth_m - T)) + a_sup * (h.depth_m - kg + 0.5 * h.super_height_m)) / \
            (a_hull + a_sup)
        x_cp = a_sup * 0.5 * (x0 + x1) / (a_hull + a_sup)
        Bk[B_WIND:B_WIND + 4] = (0.5 * RHO_AIR * fig["wind_cx"] * a_front,
                                 0.5 * RHO_AIR * fig["wind_cy"] * (a_hull + a_sup), x_cp, z_cp)
        #: the drag areas (m^2) and the centre of pressure (body x, z; m) of the wind model
        self.wind_areas_m2 = (a_front, a_hull + a_sup)
        self.wind_centre_m = (x_cp, z_cp)
        # the engine idling at its mount (aft, low: 0.25 L aft of the CoM, 0.6 KG below it)
        on = fig["engine_order_force_n"] > 0 or fig["engine_order_torque_nm"] > 0
        Bk[B_ENG:B_ENG + 12] = (1.0 if on else 0.0, fig["engine_idle_rpm"], fig["engine_order_force_n"] * mr,
                                fig["engine_order_torque_nm"] * mr * lr, 0.3, 0.2, 1.0, -0.25 * h.length_m,
                                0.0, -0.6 * kg, dist.named_rng(rng, "vehicle.engine").uniform(0, 2 * math.pi),
                                self.physics_dt)
        Bk[B_DRAFT] = T
        self._P[P_WINDK] = 0.0                           # the anisotropic model replaces the isotropic wind term
        self._P[P_DIST] = len(self._P)
        self._P = np.concatenate([self._P, Bk])
        self._wind_mean = np.array(self.wind_nw_mps, dtype=float)
        frm = math.radians(float(fig["wind_from_deg"]))
        self._wind_dir = np.array([-math.cos(frm), math.sin(frm)])      # where it blows to (N, W)
        self._wind_U = float(fig["wind_mean_mps"])
        z_top = max(1.5, h.depth_m - T + h.super_height_m)
        self._gusts = dist.gust_record(self._wind_U, float(fig["turbulence_intensity"]), str(fig["gust_spectrum"]),
                                       dist.named_rng(rng, "vehicle.wind"), z_m=z_top)
        self._gust_table = dist.periodic_table(self._gusts)
        #: the wake packets of passing craft (:class:`~.disturbances.WakeSchedule`)
        self.wakes = dist.WakeSchedule(fig, rng, g)
        #: the crew moving on deck (:class:`~.disturbances.EventSchedule` at CREW_POSITIONS_LB)
        self._crew_r = np.array([(a * h.length_m, b * B) for a, b in dist.CREW_POSITIONS_LB])
        crew = {"occupant_cluster_rate_per_min": fig["crew_cluster_rate_per_min"],
                "occupant_events_per_cluster": fig["crew_events_per_cluster"], "occupant_cluster_spread_s": 20.0,
                "occupant_load_sigma_n": fig["crew_load_sigma_n"] * mr, "occupant_ramp_s": 1.5}
        self.crew_events = dist.EventSchedule(crew, len(self._crew_r), rng, weights=(1.0, 1.0, 1.0, 1.0),
                                              name="vehicle.crew")

    def _force_inputs(self, k0: int, n: int) -> NDArray | None:
        drift = bool(self._P[P_DRIFT])
        if not self._disturbed and not drift:
            return None
        t = (k0 + np.arange(n)) * self.physics_dt
        X = np.zeros((n, X_WAKE + dist.WAKE_SLOTS * dist.WAKE_COLS + (2 if drift else 0)))
        if drift:
            S = self._state
            qa, va = self._qadr, self._vadr
            R = quat_to_dcm(S[0, qa + 3:qa + 7])
            p = S[0, qa:qa + 2] + np.outer(t - t[0], S[0, va:va + 2])   # the chunk's track, at its start velocity
            X[:, -2:] = waves.drift_force_n(self.wave_components[:, :6], p, t, self.length_m, self._beam_m,
                                            self.particulars["draft_m"], R[:2, 0])
        if not self._disturbed:
            return X
        X[:, 0], X[:, 1] = self._wind_mean
        if self._wind_U > 0.0:
            gu, gv = dist.periodic_interp(self._gust_table, dist.GUST_DT_S, t)
            d = self._wind_dir
            X[:, 0] += (self._wind_U + gu) * d[0] - gv * d[1]
            X[:, 1] += (self._wind_U + gu) * d[1] + gv * d[0]
        F = self.crew_events.loads(t)                      # (4, n): vertical load changes, + up
        X[:, X_CREW] = self._crew_r[:, 1] @ F             # r x (0, 0, F) = (y F, -x F, 0)
        X[:, X_CREW + 1] = -(self._crew_r[:, 0] @ F)
        X[:, X_WAKE:] = self.wakes.inputs(t)
        return X

    def righting_arm_m(self, heel_deg) -> NDArray:
        """The calm-water righting arm GZ (m) of this hull at each heel angle (deg, heel to starboard
        positive): the strips' buoyancy at the sinkage that carries the weight (bisection), its moment
        about the centre of gravity over the weight.  Positive: the hull rights itself."""
        heel = np.atleast_1d(np.asarray(heel_deg, dtype=float))
        out = np.empty(heel.shape)
        P = self._P.copy()
        P[P_DIST] = 0.0                                  # calm water, no lines: the hull alone
        W = np.zeros((0, 6))
        ctrl = np.zeros(self.model.nu)
        xfrc = np.zeros((self.model.nbody, 6))
        weight = self.mass_kg * float(-self.model.opt.gravity[2])
        qvel = np.zeros(6)
        for i, a in enumerate(np.radians(heel)):
            q = np.array([0.0, 0.0, 0.0, math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])
            lo, hi = -3.0 * self.length_m, 3.0 * self.length_m    # CoM height: deep (floats up) .. flying
            for _ in range(80):
                q[2] = 0.5 * (lo + hi)
                _boat_forces(0.0, q, qvel, ctrl, P, W, qvel, xfrc)
                lo, hi = (q[2], hi) if xfrc[1, 2] > weight else (lo, q[2])
            _boat_forces(0.0, q, qvel, ctrl, P, W, qvel, xfrc)
            out[i] = -xfrc[1, 3] / weight                            # heel about +x: righting moment is -x
        return out

    @staticmethod
    def check_hull(hull: object) -> str:
        """The hull name, or ConfigError naming ``vehicle.hull``."""
        if hull not in hulls.HULLS:
            raise ConfigError(f"vehicle.hull must be one of {', '.join(hulls.HULLS)}, got {hull!r}", key="vehicle.hull")
        return str(hull)

    @staticmethod
    def _scale_spec(spec: mujoco.MjSpec, h: hulls.Hull, part: dict) -> None:
        """``boat.xml`` (the launch) resized to hull ``h``: mass and inertia, the hull and superstructure
        boxes, the actuators' sites and ranges, the sensor sites (IMU low amidships, GNSS on the mast)."""
        c = hull_coefficients(h, part)
        L, B, D, kg = h.length_m, h.beam_m, h.depth_m, part["kg_m"]
        body = spec.body("hull")
        body.mass = h.mass_kg
        body.inertia = [part["I_xx"], part["I_yy"], part["I_zz"]]
        spec.geom("hull").size = [L / 2, B / 2, D / 2]
        spec.geom("hull").pos = [0.0, 0.0, D / 2 - kg]
        x0, x1 = h.super_x_m
        spec.geom("cabin").size = [(x1 - x0) / 2, h.super_half_breadth_m, h.super_height_m / 2]
        spec.geom("cabin").pos = [(x0 + x1) / 2, 0.0, D - kg + h.super_height_m / 2]
        sites = hull_sensor_sites(h, part)
        sites.update({"thruster": [-L / 2, 0.0, -kg + 0.4 * part["draft_m"]], "bow_thruster": [c["X_BOW"], 0.0, -kg + 0.5],
                      "rudder": [-L / 2, 0.0, -kg + 0.5 * part["draft_m"]]})
        for name, pos in sites.items():
            spec.site(name).pos = pos
        spec.actuator("thruster").ctrlrange = list(c["THRUST"])
        spec.actuator("bow_thruster").ctrlrange = [-c["BOW"], c["BOW"]]
        spec.actuator("thruster").dynprm[0] = 0.5 * math.sqrt(L / 8.0)
        spec.actuator("bow_thruster").dynprm[0] = 0.3 * math.sqrt(L / 8.0)

    # ------------------------------------------------------------------ model
    @classmethod
    def plan_limits(cls, *, engine: bool = True, hull: str = "launch", **_: object) -> VehicleLimits:
        """:attr:`LIMITS` (the launch; the other hulls: :func:`hull_limits`), or :attr:`DRIFTING` with the
        engine off."""
        lim = cls.LIMITS if hull == "launch" else hull_limits(hulls.HULLS[cls.check_hull(hull)])
        return lim if engine else dataclasses.replace(lim, manoeuvres=cls.DRIFTING.manoeuvres,
                                                      refusal=cls.DRIFTING.refusal)

    def _calm_water(self) -> tuple[NDArray, NDArray, NDArray, NDArray, dict, float]:
        """What the calm-water steady states solve with: the current and the wind (North, West; m/s), the hull's
        x and y axes at the start heading in (North, West), the hull coefficients and ``0.5 rho_air C_D A`` of
        the wind (kg/m)."""
        c, w = np.array(self.current_nw_mps), np.array(self.wind_nw_mps)
        ch, sh = math.cos(self.heading0_rad), math.sin(self.heading0_rad)
        ex, ey = np.array([ch, -sh]), np.array([sh, ch])
        return c, w, ex, ey, self._c, 0.5 * RHO_AIR * self._c["WIND_CDA"]

    def _drift_velocity(self) -> NDArray:
        """Steady drift velocity over ground (North, West; m/s) in calm water: water drag on the
        velocity relative to the current balances air drag on the velocity relative to the wind."""
        from scipy.optimize import fsolve

        c, w, ex, ey, k, kw = self._calm_water()

        def net(v):
            r = v - c
            ub, vb = r @ ex, r @ ey
            Fw = (-(k["X_U"] * ub + k["X_UU"] * ub * abs(ub)) * ex
                  - (k["Y_V"] * vb + k["Y_VV"] * vb * abs(vb)) * ey)
            a = w - v
            return Fw + kw * np.linalg.norm(a) * a

        v, info, _, _ = fsolve(net, c, full_output=True, xtol=1e-13)
        return v if float(np.abs(info["fvec"]).max()) < 1e-6 else c

    def _held_velocity(self) -> tuple[NDArray, float]:
        """The steady state of the helmsman's hold under power, in calm water: zero speed through the water
        along the hull, a leeway across it whose water drag balances the wind's side force, and the thrust (N)
        that balances the wind's surge force.  Returns the velocity over ground (North, West; m/s) and that
        thrust; the current alone and no thrust if it has no solution (then the speed loop finds it)."""
        from scipy.optimize import fsolve

        c, w, ex, ey, k, kw = self._calm_water()

        def net(x):
            vb, thrust = x
            v = c + vb * ey
            a = w - v
            return -(k["Y_V"] * vb + k["Y_VV"] * vb * abs(vb)) * ey + kw * np.linalg.norm(a) * a + thrust * ex

        x, info, ok, _ = fsolve(net, [0.0, 0.0], full_output=True, xtol=1e-13)
        if ok != 1 or float(np.abs(info["fvec"]).max()) > 1e-6:
            return c, 0.0
        return c + x[0] * ey, float(x[1])

    # ---------------------------------------------------------- measurement
    def _measure(self, S: NDArray) -> tuple[float, float, float]:
        """Forward speed through the water (m/s), unwrapped heading (rad), heading rate (rad/s)."""
        R, (vx, vy, vz, _, _, _), psi, psidot = self._measure_body(S)
        cx, cy = self.current_nw_mps
        u = R[0] * (vx - cx) + R[3] * (vy - cy) + R[6] * vz
        return u, psi, psidot

    # --------------------------------------------------------------- helmsman
    def _update(self, k: int) -> int:
        e = self._ctrl_every
        sch = self._schedule
        sch.advance(k)
        if not self.engine:                         # drifting: nothing to do until the plan changes
            return sch.steps_left(k)
        u, psi, psidot = self._measure(self._state)
        kind, mv = sch.kind, sch.current
        tau = (k - sch.k0) * self.physics_dt
        v_ref, a_ref, psi_ref, psidot_ref = sch.v_cmd, 0.0, sch.psi_cmd, 0.0
        if kind == "hold":
            sch.v_cmd = 0.0
            v_ref, a_ref = sch.stop_ref(tau, self.STOP_DECEL_MPS2)
        elif kind in ("accelerate", "decelerate"):
            v_ref, a_ref = sch.ramp_ref(tau)
        elif kind == "turn":
            psi_ref, psidot_ref = sch.turn_ref(tau)
        elif kind == "rotate":
            v_ref = 0.0
            psi_ref, psidot_ref = self._rotate_ref(mv, tau)
            settled = abs(psi - sch.rot_target) < math.radians(0.1) and abs(psidot) < math.radians(0.05)
            if sch.phase == "settle" and (settled or tau > self._rot_T + self.ROTATE_SETTLE_MAX_S):
                sch.finish()                        # the heading command becomes the rotate's target
                sch.start(k)
                psi_ref, psidot_ref = sch.psi_cmd, 0.0
        # speed through the water: resistance feed-forward + PI
        err = v_ref - u
        self._integral = min(2.0, max(-2.0, self._integral + err * self._dtc))
        a_cmd = a_ref + self.KP_SPEED * err + self.KI_SPEED * self._integral
        k = self._c
        thrust = k["X_U"] * v_ref + k["X_UU"] * v_ref * abs(v_ref) + self._m_eff * a_cmd
        lo, hi = self.thrust_range_n
        thrust = min(hi, max(lo, thrust))
        # heading: yaw-rate demand, then the yaw moment (damping feed-forward + rate loop)
        r_d = psidot_ref + self.K_HEADING * wrap_angle_rad(psi_ref - psi)
        r_d = max(-math.radians(20.0), min(math.radians(20.0), r_d))
        yaw_d, yaw = -r_d, -psidot                    # about Up (NWU)
        moment = k["N_R"] * yaw_d + k["N_RR"] * yaw_d * abs(yaw_d) + self._Iz_eff * self.K_RATE * (yaw_d - yaw)
        flow = u * abs(u) + k["K_SLIP"] * max(thrust, 0.0)
        rudder, bow = 0.0, 0.0
        if self.helmsman == "autopilot" and kind != "rotate" and flow > 1.0:
            rudder = self._autopilot(psi_ref - psi, psidot_ref, psidot, flow)
        elif kind != "rotate" and flow > 1.0:
            rudder = moment / (k["X_RUDDER"] * k["C_DELTA"] * flow)
            rudder = max(-self.rudder_max_rad, min(self.rudder_max_rad, rudder))
        else:
            bow = moment / k["X_BOW"]
            bow = max(self.bow_range_n[0], min(self.bow_range_n[1], bow))
        self._u[self._a_thr] = thrust
        self._u[self._a_rud] = rudder
        self._u[self._a_bow] = bow
        if self.helmsman != "autopilot" or kind == "rotate" or flow <= 1.0:
            self._rudder = rudder
        return e

    #: the autopilot's closed loop on the Nomoto model: relative damping, and the integral's pole as a fraction
    #: of the natural frequency
    AUTOPILOT_ZETA = 0.8
    AUTOPILOT_KI_FRACTION = 0.1

    @property
    def rudder_rad(self) -> float:
        """The rudder's angle now (rad, the kernel's sign: positive turns the bow to port)."""
        return float(self._rudder)

    def nomoto(self, flow: float) -> tuple[float, float]:
        """The first-order Nomoto model of the yaw, ``T r' + r = K delta`` (Fossen 2011, 7.2), at the rudder's
        flow ``u|u| + k_slip T`` (m^2/s^2): ``T = I_z' / N_r`` (s) and ``K`` (1/s per rad of rudder, heading
        clockwise) of this hull's yaw equation ``I_z' r' + N_r r = x_r C_delta flow delta`` (about Up)."""
        k = self._c
        return self._Iz_eff / k["N_R"], -k["X_RUDDER"] * k["C_DELTA"] * flow / k["N_R"]

    def autopilot_gains(self, flow: float) -> tuple[float, float, float]:
        """(Kp, Kd, Ki) of the PID heading autopilot on the heading error (rad of rudder per rad, per rad/s,
        per rad s): pole placement on the Nomoto model (Fossen 2011, 15.2.1, ``w_n = 1 / T``): the closed loop
        ``psi'' + 2 zeta w_n psi' + w_n^2 psi + (w_n^3 / 10) int psi = ...`` with ``Kp = T w_n^2 / K``,
        ``Kd = (2 zeta w_n T - 1) / K``, ``Ki = Kp w_n / 10``."""
        T, K = self.nomoto(flow)
        wn = 1.0 / T
        kp = T * wn * wn / K
        return kp, (2.0 * self.AUTOPILOT_ZETA * wn * T - 1.0) / K, kp * wn * self.AUTOPILOT_KI_FRACTION

    def _autopilot(self, err: float, psidot_ref: float, psidot: float, flow: float) -> float:
        """The rudder angle (about Up, the kernel's sign) of the PID heading autopilot: a heading deadband (the
        autopilot's weather setting), the turn rate's feed-forward ``r_ref / K``, the heading-rate damping, the
        integral (anti-windup at the rudder's limit), then the steering gear: rate-limited (SOLAS II-1
        Reg. 29.3.2: 35 deg on one side to 30 deg on the other within 28 s, 2.32 deg/s) and limited in angle."""
        e = wrap_angle_rad(err)
        db = self.autopilot_deadband_rad
        e = 0.0 if abs(e) <= db else e - math.copysign(db, e)
        kp, kd, ki = self.autopilot_gains(flow)
        _, K = self.nomoto(flow)
        if ki > 0:
            lim = self.rudder_max_rad / ki
            self._ap_integral = max(-lim, min(lim, self._ap_integral + e * self._dtc))
        # the kernel's rudder angle: K carries its sign (the rudder aft, the moment about Up)
        cmd = psidot_ref / K + kp * e + kd * (psidot_ref - psidot) + ki * self._ap_integral
        cmd = max(-self.rudder_max_rad, min(self.rudder_max_rad, cmd))
        step = self.rudder_rate_rps * self._dtc
        self._rudder = max(self._rudder - step, min(self._rudder + step, cmd))
        return self._rudder

    def _rotate_ref(self, mv: Manoeuvre, tau: float) -> tuple[float, float]:
        """Trapezoidal heading reference of a rotate: accelerate 1 deg/s^2 to ROTATE_RATE_DPS, coast, stop."""
        sch = self._schedule
        if sch.phase == "":
            sch.phase = "turn"
            sch.rot_target = sch.psi_cmd + math.radians(mv.by_deg)
            self._integral = 0.0
        A = math.radians(mv.by_deg)
        s, a = math.copysign(1.0, A), abs(A)
        w, acc = math.radians(self.ROTATE_RATE_DPS), math.radians(1.0)
        t1 = w / acc
        if a < w * t1:                               # triangular profile
            t1 = math.sqrt(a / acc)
            w = acc * t1
        t2 = a / w                                    # start of the deceleration
        T = t2 + t1
        self._rot_T = T
        if tau <= t1:
            ang, rate = 0.5 * acc * tau**2, acc * tau
        elif tau <= t2:
            ang, rate = 0.5 * acc * t1**2 + w * (tau - t1), w
        elif tau <= T:
            r = T - tau
            ang, rate = a - 0.5 * acc * r**2, acc * r
        else:
            ang, rate = a, 0.0
            sch.phase = "settle"
        return sch.rot_target - A + s * ang, s * rate

    # ------------------------------------------------------ per-step signals
    def _extras(self, states: NDArray) -> dict[str, NDArray]:
        S = np.atleast_2d(states)
        return {"hull_height_m": S[:, 2].copy()}
