"""Multi-point contact: each wheel's contact patches on its rail, and their forces.

The rigid profile tier (`_profile_geometry.py`) finds one contact point per wheel, which jumps
from the tread onto the flange. Here every wheel has candidate patches, each with its own
elastic approach, normal force, contact angle, ellipse, creepages and creep forces; the wheel's
load moves between them as the geometry and the approaches say (Knothe & Stichel 2017, sec. 4.4;
Iwnicki (ed.) 2006, ch. 4, "multi-point contact"; Shabana, Zaazaa & Sugiyama, *Railroad Vehicle
Dynamics*, 2008, ch. 5: the "elastic" or "penetration" contact formulation).

Geometry (one side, its own frame: eta lateral, positive outward to the field side; z up; the
frame of `_profile_geometry.py`). The wheel is placed by
  * d: its lateral displacement towards its own rail, relative to that rail's nominal place
    (d = s_j u - (G - G0) / 2 with s_j = +1 left, -1 right, G the local gauge and G0 the table's
    nominal one: a gauge deviation moves each rail by half of it, exactly), and
  * phi: its roll towards the side relative to the rail (side up positive), about the axle centre.
For a wheel placed so, the vertical gap between wheel point w and the rail below it is
g(w) = z_wheel(w) - z_rail(eta(w)) with the axle centre at height 0. The wheel profile is cut
into zones at fixed wheel coordinates (`PatchTable.splits`): the tread and the flange (flange
root and flank) for a plain rail. Each zone k has one candidate patch at its lowest gap:
    h_k(d, phi) = -min_{w in zone k} g(w)        (m)
is the height of the axle centre at which that patch just touches (a rigid contact). With the
axle centre at height H above the (deflected) rail, the patch's penetration is p_k = h_k - H,
its approach along its normal delta_k = p_k cos(theta_k) (theta_k the contact angle in the side
frame: the slope of the rail at the patch, roll included), and its normal force is Hertz's
(Johnson 1985, sec. 4.2; eq. 4.40 with p0 = 3N / (2 pi a b) and delta = b p0 K(e) / E*):
    delta_k = kappa_k (N_k / E*)^(2/3)   =>   N_k = E* (delta_k / kappa_k)^(3/2)  (delta_k > 0),
    kappa_k = 3 K(e) / (2 pi c_a),  a_long = c_a (N / E*)^(1/3)  (`hertz_shape`),
with the curvature sums of the patch's ellipse: rolling cos(theta) / r (the wheel's normal
curvature along x by Meusnier's theorem; the straight rail adds none) and transverse the
equivalent curvature of the zone's interpenetration region (below). No numerical parameter sets
a contact stiffness: it is Hertz's, at each patch, in series with the track support. Two loaded
patches of one wheel take approach from each other (each one's load lowers the surfaces under the
other: Boussinesq's far field, `_interaction`): delta_k = p_k cos(theta_k) - Sum_j A_kj N_j.

The patch's reference point and ellipse: the zone's interpenetration region (the virtual
penetration of Piotrowski & Kik, "A simplified model of wheel/rail contact mechanics for
non-Hertzian problems and its application in rail vehicle dynamic simulations", VSD 46, 2008;
Ayasse & Chollet, "Determination of the wheel rail contact patch in semi-Hertzian conditions",
VSD 43, 2005). At the approach delta_ref = kappa_min (N_ref / E*)^(2/3) (Hertz's, with the
curvatures at the lowest gap, at the table's reference load N_ref), the undeformed profiles
interpenetrate by e(w) = epsilon delta_ref / cos(theta) - (g(w) - g_min) (vertically,
epsilon = 0.55, `VIRTUAL_PENETRATION`); each strip of the region carries a load in proportion to
its interpenetration (Piotrowski & Kik's semi-elliptic strips: a strip's length squared
2 r e(w) cos(theta) per unit arc, arc = dw / cos(theta)), so with weights e(w)+ dw:
  * the patch sits at the weighted centre (wheel and rail coordinates, lateral position and
    depth), its contact angle is that of the resultant of the strips' normals,
    theta = atan2(<sin theta(w)>, <cos theta(w)>);
  * its rolling radius (the one that the longitudinal creepage sees) is the wheel's radius over
    the region weighted by each strip's creep coefficient: in Kalker's strip theory (each strip
    a two-dimensional rolling contact, Carter's: Haines & Ollerton, Proc. IMechE 177, 1963;
    Kalker's thesis, Delft 1967; Johnson 1985, ch. 8; the limit a/b -> 0 of Kalker's exact
    theory, C11 -> pi^2 / (4 (1 - nu))) a strip's
    longitudinal force per unit creepage is proportional to its length 2 a(w), so the weights are
    a(w) per unit arc, a^2 = 2 r e(w). The rigid slip of the strips, (V - Omega r(w)) / V, then
    has no net share on the patch where the wheel rolls free. On A-2.2's centred conformal tread
    (15.8 mm wide, two-lobed) this radius is 459.968 mm, the region's mean 459.944 mm (its
    interpenetration weights e(w), those of the strips' loads) and CONTACT's prescribed
    V / Omega 459.969 mm: F_x 11 N against CONTACT's 0.3 N (with the mean: 199 N);
  * its ellipse is Hertz's with the transverse curvature of the parabola whose region has the
    same weighted variance of the arc position s: kappa_eq = 2 epsilon delta_ref / (5 var(s))
    (a parabola gives var = 2 e / (5 kappa)). On a Hertzian gap this is Hertz's; on the
    conformal tread of S1002 on UIC60 (A-2.2, 10 kN) it gives CONTACT's approach to 1-2 % and
    patch widths 13 / 9.0 / 8.0 mm where CONTACT's are 15.8 / 9.4 / 8.2 mm (y = 0, 0.5, 1 mm).
The weights are continuous in (d, phi), so where a zone's lowest gap jumps between two minima
the patch moves continuously over the range of d where both lie within the virtual penetration
(no numerical smoothing: `smoothing` is 0 by default).

The yawed wheel (`_yawed`, at run time): a wheel yawed by psi touches its rail ahead of the axle,
where its profile circle is higher and its plane turned in; each patch's touch height rises by
dh = r (sqrt(1 + t^2 sin^2 psi) - 1) - t Y (1 - cos psi) (t = tan(gamma) the rail's slope
relative to the wheel, r its radius, Y its distance from the wheelset centre): +0.11 mm on the
flange at A-2.2's y = 6.5 mm (15.6 mrad), which brings the wheelset's rise and roll to CONTACT's
within 15 um and 2e-5 rad from 6.5 mm on (without it: 0.27 mm and 3.5e-4 rad off).

Limits, stated:
  * one patch per zone (tread | flange), each its own Hertz ellipse and its own plane; the
    patches interact elastically only through their mean approaches (Boussinesq's far field on
    a half-space, `_interaction`), not through the shapes of their pressures. At A-2.2's
    y = 5 mm the gap has two minima 10 mm apart (flange root; tread, 28 um higher, 20 um with
    the yaw's lift, beyond the virtual penetration of 17 um: two separate regions); the flange
    root's 8.2 kN takes 2.3 um of the tread's approach (the tread carries 1.41 kN; 1.76 kN
    without the interaction) and F_y is -8 N against CONTACT's 132 N (-74 N without it). CONTACT
    solves the two as one patch in one plane at its weighted angle 0.29 rad (its patches closer
    than D_COMB = 4 mm, blended up to D_SEP = 8 mm, are combined);
  * the reference point and the ellipse are those of the region at N_ref, not at each instant's
    load (the approach of the patch and its normal force are the instant's); a table serves
    loads near its N_ref (the default, 68.7 kN, the default vehicles' static wheel load). On a
    Hertzian gap N_ref does not matter;
  * the creep forces are those of an ellipse (Kalker's theory in the tangent plane at the
    reference point, at the strip-weighted rolling radius above): the distribution of the
    tractions within a conformal patch is beyond it; strips (Piotrowski & Kik's FASTSIM on the
    region) would resolve it;
  * the rigid gap is two-dimensional (the profiles in the track's cross-section); the yaw enters
    only by `_yawed`'s second-order lift of each patch and its lead ahead of the axle, not by
    a shift of the patch on the profiles (0.07 mm at the flange root of y = 6 mm, 14 mrad);
  * N_ref's Hertz approach uses the curvatures at the lowest gap (floored at
    `HERTZ_CURVATURE_FLOOR`); the region is the zone's points within the virtual penetration,
    connected or not.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._hertz import hertz_shape, reduced_modulus
from ._kalker import a_over_b_at_abscissa, coefficients_at_area, kalker_abscissa, kalker_at_abscissa, pow15
from ._profile_geometry import (
    FLANGE_BACK_SPACING,
    HALF_CONTACT_DISTANCE,
    HERTZ_CURVATURE_FLOOR,
    NOMINAL_RADIUS,
    _Setup,
    _cell,
    _cell_table,
    _hermite_coefficients,
    _prepare,
    bicubic_cell_weights,
    inclination_angle,
)
from ._profiles import RailProfile, WheelProfile, rail_60e1, s1002

PATCH_FIELDS = ("height", "angle", "delta_r", "lateral", "depth", "kalker_abscissa", "area_factor", "approach_factor",
                "rail_coordinate", "wheel_coordinate")
"""Fields tabulated per patch (`PatchTable`), in this order:
height h_k (m, axle-centre height at touch), angle theta_k (rad, contact angle in the side frame,
roll included, positive where the rail rises outwards), delta_r (m, rolling radius at the patch
minus r0), lateral (m, lateral distance of the patch from the axle centre minus b, outwards
positive), depth (m, height of the axle centre above the patch minus r0), kalker_abscissa
(Kalker's table axis of the ellipse's a/b), area_factor (a b / (N/E*)^(2/3), m^(2/3)),
approach_factor kappa (m^(1/3)), rail_coordinate (m, the patch on the rail profile, its own y),
wheel_coordinate (m, on the wheel profile)."""
_NF = len(PATCH_FIELDS)
REFERENCE_LOAD = 68.67e3
"""N: the default reference load of a patch table (`PatchTable.build`), the static wheel load
of the default vehicles (56 t on eight wheels: K&KA 2021 Table 1's masses, g = 9.81 m/s^2)."""
VIRTUAL_PENETRATION = 0.55
"""epsilon: the share of the approach at which the interpenetration region of the undeformed
profiles stands for the contact area (Piotrowski & Kik, VSD 46, 2008, sec. 3: 0.55 from their
comparison with half-space solutions; Hertz's sphere gives exactly 0.5)."""
_F = {name: i for i, name in enumerate(PATCH_FIELDS)}
_RUNNING = _F["rail_coordinate"]  # the fields before it are those the forces read


def _zone_split(prep, gauge_shift: float) -> float:
    """Wheel coordinate between the tread and the flange zone: where the gap has its local
    maximum between the tread's and the flange's minima just before the contact jumps onto the
    flange (found on the centred-roll side problem, scanning d)."""
    best = None
    for d in np.arange(0.0, 0.020, 1e-4):
        eta = d + prep.Yw
        g = prep.Zw - _rail_height(prep, eta - gauge_shift)
        inner = np.ones(g.size - 2, bool)
        mins = np.nonzero(inner & (g[1:-1] < g[:-2]) & (g[1:-1] <= g[2:]))[0] + 1
        if mins.size >= 2:
            # the two lowest minima; the flange's is the one at smaller w (towards the flange)
            two = mins[np.argsort(g[mins])[:2]]
            lo_k, hi_k = sorted(two)
            if prep.w[lo_k] < -0.015 and g[lo_k] - g[hi_k] < 1e-3:
                seg = slice(lo_k, hi_k + 1)
                best = float(prep.w[lo_k + int(np.argmax(g[seg]))])
        elif best is not None:
            break
    if best is None:
        raise ValueError("no flange zone found: the wheel's gap over its rail never has a second minimum towards the "
                         "flange (a wheel without a flange, or profiles in the wrong frame)")
    return best


def _rail_height(prep, eta):
    """Rail surface height at eta (side frame, before the gauge shift), continued beyond the
    head's ends along its end slopes (steep, about 80 degrees: `_prepare` keeps the surface up to
    there), so a wheel zone outside the head has a large finite gap rather than none."""
    e, z = prep.rail_eta, prep.rail_z
    s0 = (z[1] - z[0]) / (e[1] - e[0])
    s1 = (z[-1] - z[-2]) / (e[-1] - e[-2])
    inside = np.interp(eta, e, z)
    return np.where(eta < e[0], z[0] + s0 * (eta - e[0]), np.where(eta > e[-1], z[-1] + s1 * (eta - e[-1]), inside))


def _side_patches(prep, wcurve, rcurve, d, phi, shift, splits, radius, half_distance, region=None):
    """Per-row candidate patches of one side: (rows, P, fields) numpy, P = len(splits) + 1.

    region: None (each zone's patch at its lowest gap, the Hertz ellipse of the curvatures
    there) or (E*, reference load N_ref, epsilon): the zone's patch from its interpenetration
    region at the virtual penetration epsilon delta_ref (module docstring)."""
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    Yw, Zw = prep.Yw[None, :], prep.Zw[None, :]
    eta = d[:, None] + Yw * c - Zw * s
    zw = Yw * s + Zw * c
    zr = _rail_height(prep, eta - shift)
    gap = zw - zr
    edges = [np.inf, *splits, -np.inf]
    out = np.empty((d.size, len(edges) - 1, _NF))
    rows = np.arange(d.size)
    cc, ss = np.cos(phi), np.sin(phi)
    for z in range(len(edges) - 1):
        inzone = (prep.w < edges[z]) & (prep.w >= edges[z + 1])
        idx = np.nonzero(inzone)[0]
        gz = gap[:, idx]
        kz = np.argmin(gz, axis=1)
        kz = np.clip(kz, 1, idx.size - 2)
        gm, g0, gp = gz[rows, kz - 1], gz[rows, kz], gz[rows, kz + 1]
        den = gm - 2 * g0 + gp
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(np.isfinite(den) & (den > 0), 0.5 * (gm - gp) / den, 0.0)
        t = np.clip(t, -0.5, 0.5)
        gmin = np.where(np.isfinite(g0 - 0.25 * (gm - gp) * t), g0 - 0.25 * (gm - gp) * t, g0)
        kf = idx[kz] + t
        wc = np.interp(kf, np.arange(prep.w.size), prep.w)
        z_w, dz_w, d2z_w = wcurve.at(wc)
        Ywc = prep.Yw[0] + (wc - prep.w[0])  # Yw is affine in w (slope 1)
        Zwc = -radius + z_w
        eta_c = d + Ywc * cc - Zwc * ss
        z_c = Ywc * ss + Zwc * cc  # height of the patch relative to the axle centre
        yl = np.interp(eta_c - shift, prep.rail_eta, prep.rail_y_local)
        slope = np.interp(eta_c - shift, prep.rail_eta, prep.rail_slope)
        angle = np.arctan(slope)
        _, rdz, rd2z = rcurve.at(yl)
        k_wheel = d2z_w / (1 + dz_w**2) ** 1.5
        k_rail = -rd2z / (1 + rdz**2) ** 1.5
        dr = -z_w
        shape = hertz_shape(jnp.asarray(np.cos(angle) / (radius + dr)),
                            jnp.asarray(np.maximum(k_wheel + k_rail, HERTZ_CURVATURE_FLOOR)))
        a_over_b, area, kappa = (np.asarray(f) for f in shape)
        lateral = (eta_c - d) - half_distance
        depth = -z_c - radius
        if region is not None:  # the zone's patch as its interpenetration region's centre (`_side_patches`)
            e_star, load, eps = region
            wz_s, dwz_s, _ = wcurve.at(prep.w[idx])
            arc = np.concatenate([[0.0], np.cumsum(np.sqrt(1 + dwz_s[1:] ** 2) * np.diff(prep.w[idx]))])
            eta_s = eta[:, idx]
            th = np.arctan(np.interp(eta_s - shift, prep.rail_eta, prep.rail_slope))
            delta = kappa * (load / e_star) ** (2.0 / 3.0)  # Hertz's approach of the rigid contact, N_ref
            h = np.maximum((eps * delta / np.cos(angle))[:, None] - (gz - gmin[:, None]), 0.0)
            wsum = h.sum(axis=1)
            ok = wsum > 0
            wgt = np.where(ok[:, None], h / np.where(ok, wsum, 1.0)[:, None], 0.0)
            mean = lambda f: np.sum(wgt * f, axis=1)  # noqa: E731
            fix = lambda new, old: np.where(ok, new, old)  # noqa: E731
            s_bar = mean(arc[None, :])
            var = mean((arc[None, :] - s_bar[:, None]) ** 2)
            k_eq = np.where(ok & (var > 0), 2.0 * eps * delta / (5.0 * np.maximum(var, 1e-30)), k_wheel + k_rail)
            angle = fix(np.arctan2(mean(np.sin(th)), mean(np.cos(th))), angle)
            # the rolling radius of the longitudinal creepage: the strips' radii weighted by their
            # creep coefficients, each strip a two-dimensional rolling contact whose force per unit
            # creepage is proportional to its length 2 a(w), a^2 = 2 r e (Kalker's strip theory)
            strip = np.sqrt(h * (radius - wz_s)[None, :]) / np.cos(th)
            ssum = strip.sum(axis=1)
            dr = fix(np.sum(strip * -wz_s[None, :], axis=1) / np.where(ok, ssum, 1.0), dr)
            eta_r = mean(eta_s)
            lateral = fix((eta_r - d) - half_distance, lateral)
            depth = fix(-mean(zw[:, idx]) - radius, depth)
            yl = fix(np.interp(eta_r - shift, prep.rail_eta, prep.rail_y_local), yl)
            wc = fix(mean(prep.w[idx][None, :]), wc)
            a_over_b, area, kappa = (np.asarray(f) for f in hertz_shape(
                jnp.asarray(np.cos(angle) / (radius + dr)), jnp.asarray(np.maximum(k_eq, HERTZ_CURVATURE_FLOOR))))

        out[:, z, _F["height"]] = -gmin
        out[:, z, _F["angle"]] = angle
        out[:, z, _F["delta_r"]] = dr
        out[:, z, _F["lateral"]] = lateral
        out[:, z, _F["depth"]] = depth
        out[:, z, _F["kalker_abscissa"]] = np.asarray(kalker_abscissa(a_over_b))
        out[:, z, _F["area_factor"]] = area
        out[:, z, _F["approach_factor"]] = kappa
        out[:, z, _F["rail_coordinate"]] = yl
        out[:, z, _F["wheel_coordinate"]] = wc
    return out


class PatchPoints(NamedTuple):
    """Candidate patches of wheels at given (d, phi): every field (..., P) (`PATCH_FIELDS`)."""

    height: Float[Array, "... P"]
    angle: Float[Array, "... P"]
    delta_r: Float[Array, "... P"]
    lateral: Float[Array, "... P"]
    depth: Float[Array, "... P"]
    kalker_abscissa: Float[Array, "... P"]
    area_factor: Float[Array, "... P"]
    approach_factor: Float[Array, "... P"]
    rail_coordinate: Float[Array, "... P"]
    wheel_coordinate: Float[Array, "... P"]


class PatchTable(eqx.Module):
    """Candidate contact patches of one wheel on its rail, tabulated in (d, phi), C1.

    `table(d, phi)` -> `PatchPoints` (module docstring for d, phi and the fields). Built by
    `PatchTable.build` (numpy, seconds); the same wheel and rail serve both sides (each side
    in its own frame, so the mirror symmetry is exact). Interpolation: bicubic Hermite per
    cell with monotone (PCHIP) node slopes (`_profile_geometry._hermite_coefficients`), after a
    Gaussian smoothing of width `smoothing` along d (and the matching roll, smoothing / r0,
    along phi) of every field but the height, whose kinks at a jump of the lowest point are
    the geometry's. Outside the table d and phi are clamped.
    """

    coefficients: Float[Array, "cells fields 16"]
    d0: float = eqx.field(static=True)
    d_step: float = eqx.field(static=True)
    n_d: int = eqx.field(static=True)
    phi0: float = eqx.field(static=True)
    phi_step: float = eqx.field(static=True)
    n_phi: int = eqx.field(static=True)
    n_patches: int = eqx.field(static=True)
    splits: tuple = eqx.field(static=True)
    nominal_gauge: float = eqx.field(static=True)
    inclination: float = eqx.field(static=True)
    radius: float = eqx.field(static=True)
    half_distance: float = eqx.field(static=True)
    flange_back_spacing: float = eqx.field(static=True)
    smoothing: float = eqx.field(static=True)
    centre: tuple = eqx.field(static=True)
    """(height h (m), contact angle (rad), approach factor kappa (m^(1/3))) of the highest patch of
    the centred wheel (d = 0, phi = 0, a table node): the static reference of the dynamics."""
    description: str = eqx.field(static=True, default="")

    @classmethod
    def build(
        cls,
        wheel: WheelProfile | None = None,
        rail: RailProfile | None = None,
        inclination: float = 1 / 40,
        *,
        nominal_gauge: float = 1.435,
        d_range: tuple = (-0.026, 0.016),
        d_step: float = 1.0e-4,
        roll_max: float = 0.02,
        roll_step: float = 1.0e-3,
        smoothing: float = 0.0,
        flange_back_spacing: float = FLANGE_BACK_SPACING,
        radius: float = NOMINAL_RADIUS,
        half_distance: float = HALF_CONTACT_DISTANCE,
        splits: tuple | None = None,
        wheel_step: float = 1.0e-4,
        reference_load: float | None = REFERENCE_LOAD,
        youngs_modulus: float = 2.1e11,
        poisson_ratio: float = 0.28,
        virtual_penetration: float = VIRTUAL_PENETRATION,
    ) -> "PatchTable":
        """Tabulate the candidate patches (module docstring).

        **Arguments:** wheel, rail (default S1002 on 60E1); inclination (slope, 1/40; 0 for a
        rail file already canted); nominal_gauge G0 (m, where d = s_j u); d_range, d_step (m):
        the wheel's displacement towards its rail; roll_max, roll_step (rad): the wheel's roll
        relative to its rail; smoothing (m, 0 for none); flange_back_spacing A_R, radius r0,
        half_distance b (m); splits: wheel coordinates (m) between zones, decreasing (default:
        one split between tread and flange, `_zone_split`); wheel_step (m); reference_load
        N_ref (N), youngs_modulus, poisson_ratio: the load and material at whose Hertz approach
        each zone's interpenetration region gives its patch's reference point and equivalent
        ellipse (module docstring; None: the patch at the zone's lowest gap with the Hertz
        ellipse of the curvatures there); virtual_penetration epsilon (Piotrowski & Kik 2008).
        """
        region = None if reference_load is None else (
            float(reduced_modulus(youngs_modulus, poisson_ratio)), float(reference_load), float(virtual_penetration))
        wheel = s1002() if wheel is None else wheel
        rail = rail_60e1() if rail is None else rail
        setup = _Setup(wheel, rail, flange_back_spacing, radius, half_distance, wheel_step)
        prep, wcurve, rcurve = _prepare(setup, inclination_angle(inclination))
        shift = nominal_gauge / 2 - prep.gauge_eta
        if splits is None:
            splits = (_zone_split(prep, shift),)
        splits = tuple(float(s) for s in splits)
        n_d = int(round((d_range[1] - d_range[0]) / d_step)) + 1
        dd = d_range[0] + d_step * np.arange(n_d)
        n_phi = 2 * int(round(roll_max / roll_step)) + 1
        pp = -roll_max + roll_step * np.arange(n_phi)
        P, D = np.meshgrid(pp, dd, indexing="ij")
        rows = []
        for start in range(0, P.size, 4000):
            sl = slice(start, start + 4000)
            rows.append(_side_patches(prep, wcurve, rcurve, D.ravel()[sl], P.ravel()[sl], shift, splits, radius,
                                      half_distance, region))
        fields = np.concatenate(rows).reshape(n_phi, n_d, len(splits) + 1, _NF)
        if smoothing > 0:
            from scipy.ndimage import gaussian_filter1d

            smooth = fields.copy()
            smooth = gaussian_filter1d(smooth, sigma=0.5 * smoothing / d_step, axis=1, mode="nearest")
            smooth = gaussian_filter1d(smooth, sigma=0.5 * smoothing / radius / roll_step, axis=0, mode="nearest")
            smooth[..., _F["height"]] = fields[..., _F["height"]]
            fields = smooth
        i0, j0 = int(np.argmin(np.abs(dd))), int(np.argmin(np.abs(pp)))
        if abs(dd[i0]) > 1e-12 or abs(pp[j0]) > 1e-12:
            raise ValueError(f"d_range {d_range} and roll_max {roll_max} must put d = 0 and phi = 0 on the grid")
        k0 = int(np.argmax(fields[j0, i0, :, _F["height"]]))
        centre = tuple(float(fields[j0, i0, k0, _F[f]]) for f in ("height", "angle", "approach_factor"))
        flat = fields.reshape(n_phi, n_d, -1)
        coeffs = _cell_table(_hermite_coefficients(flat, d_step, roll_step))
        return cls(
            coefficients=jnp.asarray(coeffs), d0=float(dd[0]), d_step=float(d_step), n_d=n_d, phi0=float(pp[0]),
            phi_step=float(roll_step), n_phi=n_phi, n_patches=len(splits) + 1, splits=splits,
            nominal_gauge=float(nominal_gauge), inclination=float(inclination), radius=float(radius),
            half_distance=float(half_distance), flange_back_spacing=float(flange_back_spacing), smoothing=float(smoothing),
            centre=centre, description=f"{wheel.name} on {rail.name} at inclination {inclination:g}, A_R {flange_back_spacing} m, "
                        f"r0 {radius} m; zones split at w = {', '.join(f'{s * 1e3:.2f}' for s in splits)} mm",
        )

    @property
    def rail_bodies(self) -> tuple:
        """The rail body of each patch (`_interaction`): one rail carries every zone's patch."""
        return (0,) * self.n_patches

    @staticmethod
    def default(inclination: float = 1 / 40) -> "PatchTable":
        """S1002 on 60E1 at the inclination (1:40 by default), cached per precision."""
        return _default_table(float(inclination), bool(jax.config.jax_enable_x64))

    def __call__(self, d, phi, rates=None):
        """Candidate patches at displacement d (m) and roll phi (rad), any broadcast shapes.

        With rates = (dd/dt, dphi/dt), also the fields' rates (the same patch's derivative):
        a pair of `PatchPoints`."""
        d = jnp.asarray(d, dtype=float)
        phi = jnp.asarray(phi, dtype=float)
        d, phi = jnp.broadcast_arrays(d, phi)
        i, t, in_d = _cell(d, self.d0, self.d_step, self.n_d)
        j, s, in_p = _cell(phi, self.phi0, self.phi_step, self.n_phi)
        rate_t = rate_s = None
        if rates is not None:  # the local coordinates' rates, zero where d or phi is clamped to the table
            rate_t = jnp.where(in_d, rates[0] / self.d_step, 0.0)
            rate_s = jnp.where(in_p, rates[1] / self.phi_step, 0.0)
        w = _once(bicubic_cell_weights(t, s, rate_t, rate_s))  # (..., outputs, 16), not again for each field
        cell = _once(j * (self.n_d - 1) + i)  # not again for each coefficient gathered
        per_patch = self.coefficients.reshape(-1, self.n_patches, _NF, 16)

        def fields(lo, hi, weights):  # fields lo..hi-1 of every patch, (..., P, hi - lo): one reduction
            rows = per_patch[:, :, lo:hi].at[cell].get(mode="promise_in_bounds")  # (..., P, hi - lo, 16)
            return jnp.sum(weights[..., None, None, :] * rows, axis=-1)

        def points(parts):  # each field a slice of its part (no concatenation: each is read on its own)
            return PatchPoints(*(part[..., k] for part in parts for k in range(part.shape[-1])))

        # the fields that the forces read in one gather, the patches' coordinates on the profiles
        # (a diagnostic) in another, and the rates of the height apart from the rest: a field that
        # is not used is not interpolated
        value = points([fields(0, _RUNNING, w[..., 0, :]), fields(_RUNNING, _NF, w[..., 0, :])])
        if rates is None:
            return value
        w1 = w[..., 1, :]
        return value, points([fields(0, 1, w1), fields(1, _RUNNING, w1), fields(_RUNNING, _NF, w1)])


@functools.cache
def _default_table(inclination: float, x64: bool) -> PatchTable:
    return PatchTable.build(inclination=inclination)


class WheelContact(NamedTuple):
    """Contact of wheels on their rails (leading shape of the wheels, patch axis last)."""

    normal: Float[Array, "... P"]  # N, normal force of each patch
    creep_longitudinal: Float[Array, "... P"]  # N, along x (rail on wheel)
    creep_lateral: Float[Array, "... P"]  # N, in the patch's plane, along its lateral axis
    spin_moment: Float[Array, "... P"]  # N m, about the patch's normal
    force: Float[Array, "... 3"]  # N, total force of the rail on the wheel, track frame (x, y, z)
    moment: Float[Array, "... 3"]  # N m, its moment about the wheelset centre, track frame
    rail_deflection: Float[Array, "..."]  # m, the rail's vertical deflection under the wheel
    semi_axes: Float[Array, "... P 2"]  # m, each patch's Hertz semi-axes (a along x, b lateral)
    patches: PatchPoints  # the candidate patches' geometry


CREEP_LAWS = ("linear", "vermeulen_johnson", "polach", "fastsim")
"""Creep laws of the patches: Kalker's linear theory, its Vermeulen-Johnson saturation, Polach's
method (`polach_creep_forces`, kA = kS = 1, constant friction) and Kalker's FASTSIM
(`fastsim_creep_forces`, 20 x 20 strips), each with the patch's own ellipse."""
_NEWTON_STEPS = 3
"""Newton steps on the highest patch's penetration and the patches' approaches together
(`_coupled_step`) before the last, traced one. From the start (the highest patch alone on the
support), on the two-patch wheel of tests/test_multipoint.py's derivative check (the flange root
and the tread sharing 104 kN): the loads agree with 40 steps' to 1e-8 N after 3 steps (1e-5 N
after 2), and the derivatives of the accelerations with central differences to 1.2e-7 after 3
or 4 (the normal load's derivative along u 5e-6 off after 2). Without the interaction, Newton on the penetration alone needed 4 for
the derivative with respect to Young's modulus (3e-5 after 3); with it the approaches' step
takes up the patches' load sharing, which had set that count."""


def _once(tree):
    """The arrays of `tree`, computed once. XLA:CPU fuses an elementwise producer into every
    consumer, so a value that several outputs read (a sine, a creep force) is computed again in
    each of them, and `jax.lax.optimization_barrier` is no barrier on CPU; a reduction is
    computed once, so each array is passed through a sum of itself and zeros (exact)."""
    def one(x):
        return jnp.sum(jnp.stack([x, jnp.zeros_like(x)]), axis=0)

    return jax.tree_util.tree_map(one, tree)


def _interaction(bodies, x_c, y_c, rho, area, e_star):
    """Influence coefficients of a wheel's patches on one another, (..., P, P) (m/N, zero on the
    diagonal): the mean approach that patch j's load takes from patch k.

    Boussinesq's point load on an elastic half-space (Johnson 1985, eq. 3.21b): at distance r
    the surface moves u = (1 - nu^2) N / (pi E r); the wheel and the rail both yield, so two
    patches on the same wheel and the same rail body interact by
        A_kj = c_kj / (pi E* r_kj),   r_kj^2 = |p_k - p_j|^2 + (4 / (3 pi))^2 a_j b_j,
    E* = E / (2 (1 - nu^2)), c_kj = 1 on one rail body and 1/2 between two (a switch and a stock
    rail, a wing rail and a nose: only the wheel couples them); p = (x_c, y_c, -rho) the patches'
    points in the wheelset frame. The term under the root is the patch's own size: at r = 0 it
    gives the approach at the centre of a Hertz pressure p0 (1 - r^2 / a^2)^(1/2) on a circle
    of radius a, 3 N / (4 a E*) (Johnson sec. 3.4), so the coefficient stays finite where two
    patches meet; area: a_j b_j (m^2), the patches' areas at the normal-force solve's start
    (it matters only where the patches are closer than their size). Against the exact
    displacement outside a Hertz pressure (tests/test_multipoint.py): exact at r = 0, 22 % low
    at r = a, 4.8 % at 2a, 0.8 % at 5a, 0.2 % at 10a.
    bodies: the table's rail body of each patch (`rail_bodies`)."""
    dist2 = sum((c[..., :, None] - c[..., None, :]) ** 2 for c in jnp.broadcast_arrays(x_c, y_c, rho))
    b = np.asarray(bodies)
    share = np.where(b[:, None] == b[None, :], 1.0, 0.5) * (1.0 - np.eye(b.size)) / np.pi
    r2 = jnp.where(share > 0, dist2 + (4.0 / (3.0 * np.pi)) ** 2 * area[..., None, :], 0.0)
    # 0 where r vanishes: the diagonal, and an unloaded patch at another's place (the sections'
    # absent heads), with no root of 0 in the derivative
    inverse = jnp.where(r2 > 0, jax.lax.rsqrt(jnp.where(r2 > 0, r2, 1.0)), 0.0)
    return jnp.asarray(share) * inverse / e_star


def _per_patch(x):
    """The patches of (..., P) as a list of P arrays (...): the normal solve works on them patch by
    patch, unrolled over the static P, so that its sums over the patches are additions that XLA
    fuses rather than reductions, each of which is a kernel of its own."""
    return [x[..., k] for k in range(x.shape[-1])]


def _patch_sum(x):
    """Sum over the patch axis (the last) as additions (`_per_patch`)."""
    return sum(_per_patch(x))


def _approaches(q, excess, rate):
    """Each patch's approach over its kappa_k, s0_k = delta_k / kappa_k (so that its Hertz normal
    force is N_k = E* s0_k^(3/2)), at the highest patch's vertical penetration q (m), without the
    patches' interaction (`_coupled_step`): patch k penetrates by q - excess_k, its approach is
    that times cos(angle_k), so s0_k = max(q - excess_k, 0) rate_k with rate_k = cos(angle_k) /
    kappa_k. s is linear in the approach, so the ellipse's size and the creep coefficients have
    finite derivatives where a patch opens. excess, rate (..., P); a list of P arrays (`_per_patch`)."""
    return [jnp.maximum((q - e) * c, 0.0) for e, c in zip(_per_patch(excess), _per_patch(rate))]


def _coupled_residual(start, scaled, interaction):
    """The balance of a wheel's patches with their elastic interaction (`_interaction`), in units
    of each patch's approach over its kappa_k, s_k = delta_k / kappa_k (N_k = E* s_k^(3/2)):
        F_k(s) = s_k - max(s0_k - Sum_j T_kj s_j^(3/2), 0),   T_kj = A_kj E* / kappa_k,
    s0 = `start` the approaches without the interaction (`_approaches`); T_kk = 0. Per patch:
    start, scaled lists of P arrays, interaction (..., P, P). Returns (F, whether patch k is
    loaded), lists."""
    loads = [pow15(x) for x in scaled]
    free = [s0 - sum(interaction[..., k, j] * n for j, n in enumerate(loads) if j != k) for k, s0 in enumerate(start)]
    return [x - jnp.maximum(f, 0.0) for x, f in zip(scaled, free)], [f > 0 for f in free]


def _coupled_slope(start, scaled, interaction):
    """dF/ds of `_coupled_residual`: M_kj = delta_kj + [patch k loaded] T_kj 1.5 s_j^(1/2), a list
    of P lists (k, j)."""
    loaded = _coupled_residual(start, scaled, interaction)[1]
    roots = [1.5 * jnp.sqrt(x) for x in scaled]
    return [[jnp.ones_like(r) if j == k else jnp.where(lk, interaction[..., k, j] * r, 0.0) for j, r in enumerate(roots)]
            for k, lk in enumerate(loaded)]


def _coupled_step(start, scaled, interaction, slope):
    """One Newton step on the patches' approaches from `scaled`, M ds = -F (`_coupled_residual`)
    with the slope M given (`_coupled_slope`; held fixed, the step from a converged s is the
    implicit function's derivative), by Gaussian elimination (`_eliminate`); lists of P arrays."""
    residual = _coupled_residual(start, scaled, interaction)[0]
    return [jnp.maximum(x - dx, 0.0) for x, dx in zip(scaled, _eliminate(slope, residual))]


def _eliminate(a, r):
    """x with a x = r for a batch of small systems, a a list of P lists of arrays and r a list of P
    arrays: Gaussian elimination unrolled over the static P, no pivoting: a's diagonal is 1 and
    its other entries are the coupling of one patch's load to another's approach, small where
    the patches are apart (tests/test_multipoint.py holds it against numpy.linalg.solve)."""
    n = len(r)
    a, r = [list(row) for row in a], list(r)
    for k in range(n):
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            a[i] = [a[i][j] - f * a[k][j] for j in range(n)]
            r[i] = r[i] - f * r[k]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (r[i] - sum((a[i][j] * x[j] for j in range(i + 1, n)), jnp.zeros_like(r[i]))) / a[i][i]
    return x


def _tangential(normal, scaled, creep, patches, youngs_modulus, poisson_ratio, friction, law, kalker=None):
    """Creep forces of each patch in its own plane: (F_x, F_e, M_n), N, N, N m (rail on wheel),
    and Kalker's coefficients f_ij = G a b C_ij ... (`_kalker.py`) from the patch's ellipse,
    a b = area_factor (N / E*)^(2/3) = area_factor * scaled; kalker: the C_ij at the patches'
    abscissae, where already looked up."""
    from ._creep import CreepForces, linear_creep_forces, saturate

    ab = patches.area_factor * scaled
    coeff = coefficients_at_area(ab, patches.kalker_abscissa, youngs_modulus, poisson_ratio, kalker)
    if law in ("polach", "fastsim"):
        from ._fastsim import fastsim_creep_forces
        from ._polach import polach_creep_forces

        a_over_b = a_over_b_at_abscissa(patches.kalker_abscissa)
        g = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
        open_ = ab > 0
        ab_safe = jnp.where(open_, ab, 1.0)  # double where: no derivative through sqrt at a closed patch
        a = jnp.where(open_, jnp.sqrt(ab_safe * a_over_b), 0.0)
        b = jnp.where(open_, jnp.sqrt(ab_safe / a_over_b), 0.0)
        law_fn = polach_creep_forces if law == "polach" else fastsim_creep_forces
        n_safe = jnp.where(open_, normal, 1.0)
        f = law_fn(creep, n_safe, jnp.where(open_, a, 1e-3), jnp.where(open_, b, 1e-3), friction, g, poisson_ratio)
        zero = lambda x: jnp.where(open_, x, 0.0)  # noqa: E731
        return CreepForces(zero(f.longitudinal), zero(f.lateral), zero(f.spin_moment)), coeff
    forces = linear_creep_forces(creep, coeff)
    if law == "vermeulen_johnson":
        forces = saturate(forces, normal, friction)
    return forces, coeff


def _linear_vertical(cos_angle, sin_angle, side, patches, creep, youngs_modulus, poisson_ratio, kalker):
    """(c, alpha), each (..., P): a patch's vertical force under Kalker's linear law as a function
    of its scaled approach s (N = E* s^(3/2), a b = area_factor s, `_tangential`),
        N cos(theta) + side F_e sin(theta) = c s^(3/2) + alpha s,
    since F_e = -(f22 xi_e + f23 spin) with f22 = G a b C22 linear in s and f23 = G (a b)^(3/2) C23
    in s^(3/2) (`coefficients_at_area`, here at s = 1): the normal solve's balance without a
    creep-force evaluation at each Newton step (tests/test_multipoint.py holds it against
    `_tangential`)."""
    unit = coefficients_at_area(patches.area_factor, patches.kalker_abscissa, youngs_modulus, poisson_ratio, kalker)
    lateral = -side * sin_angle
    e_star = reduced_modulus(youngs_modulus, poisson_ratio)
    return e_star * cos_angle + lateral * unit.f23 * creep.spin, lateral * unit.f22 * creep.lateral


def _yawed(pts, rates, t, yaw, yaw_rate, r0, b):
    """The patches of a yawed wheel: (pts, rates) with the heights raised by dh_k, and
    sin(theta*_k), the azimuth of the patch ahead of the axle.

    A wheel yawed by psi on a rail prismatic along x touches it, on its profile circle at the
    patch (radius r = r0 + delta_r, at Y = b + lateral from the wheelset centre, the rail's
    slope t = tan(gamma) relative to the wheel), at the azimuth theta* ahead of the axle where
    the circle's tangent lies in the rail's tangent plane, tan(theta*) = t sin(psi); there the
    circle is higher by r (1 - cos theta*) and further out by r sin(theta*) sin(psi), and the
    circle's plane is turned in by Y (1 - cos psi). For a locally plane rail the touch height
    rises by
        dh = r (sqrt(1 + t^2 sin^2 psi) - 1) - t Y (1 - cos psi)          (m),
    second order in psi (Wickens 2003, ch. 2: the contact of a yawed wheelset, whose contact
    point leads the axle by x_c = r sin theta*; Shabana et al. 2008, ch. 5; the three-dimensional
    contact search of CONTACT, Vollebregt, user guide, module 1). At A-2.2's 15.6 mrad on the
    flange (t = 2.3): dh = +0.11 mm, as CONTACT's rise says; at the flange root of y = 6 mm
    (t = 0.45): -24 um. t: tan(gamma) of each patch."""
    r = r0 + pts.delta_r
    Y = b + pts.lateral
    sp, cp = jnp.sin(yaw)[:, None, None], jnp.cos(yaw)[:, None, None]
    root = jnp.sqrt(1.0 + (t * sp) ** 2)
    dh = r * (root - 1.0) - t * Y * (1.0 - cp)
    ddh = (r * t * t * sp * cp / root - t * Y * sp) * yaw_rate[:, None, None]
    return pts._replace(height=pts.height + dh), rates._replace(height=rates.height + ddh), t * sp / root


def wheelset_patch_contact(
    table: PatchTable,
    d: Float[Array, "w 2"],
    phi: Float[Array, "w 2"],
    height: Float[Array, "w 2"],
    *,
    d_rate,
    phi_rate,
    height_rate,
    speed,
    lateral_velocity: Float[Array, "w"],
    vertical_velocity: Float[Array, "w 2"],
    roll_rate: Float[Array, "w"],
    yaw: Float[Array, "w"],
    yaw_rate: Float[Array, "w"],
    stiffness: Float[Array, "w 2"],
    damping,
    youngs_modulus,
    poisson_ratio,
    friction,
    creep_law: str = "linear",
    spin=None,
) -> WheelContact:
    """Patch forces of wheelsets on their rails, each rail on a spring-damper support.

    **Arguments** (w wheelsets, side axis: 0 left, 1 right; SI units):
      * table: the candidate patches (`PatchTable`); d, phi: each wheel's displacement
        towards and roll relative to its rail (module docstring) and their rates;
      * height: each wheel's axle-centre height above its undeflected rail (the table's datum)
        and its rate (m/s);
      * speed V (m/s); lateral_velocity (w,): the wheelset's lateral velocity relative to the
        track (m/s); vertical_velocity (w, 2): the axle centre's vertical velocity relative to
        each rail's geometry (m/s); roll_rate (w,): the wheelset's roll rate (rad/s); yaw (w,):
        its yaw relative to the track (rad); yaw_rate (w,) (rad/s);
      * stiffness (w, 2): each rail's vertical point stiffness under the wheel (N/m); damping
        (N s/m);
      * youngs_modulus (Pa), poisson_ratio, friction (-); creep_law (`CREEP_LAWS`);
      * spin: the wheelsets' angular velocity about their axles (rad/s, (w,)); None: the spin
        at which the linear longitudinal creep forces give the axle no torque (a free,
        unbraked wheelset), Sum_k f11_k rho_k xi_x,k = 0.

    **Equations** (per wheel, patch k; s = +1 left, -1 right; theta_k the patch's contact
    angle; track frame x forward, y left, z up):
      * the rail's deflection w solves the series balance of the support and the patches,
            k w + c w_dot = Sum_k [N_k cos(theta_k) + s F_e,k sin(theta_k)],
            N_k = E* (max(delta_k, 0) / kappa_k)^(3/2),
            delta_k = (h_k - H - w) cos(theta_k) - Sum_j A_kj N_j
        (Hertz, with the other patches' elastic interaction A_kj, `_interaction`),
        with w_dot from the patch heights' rates, weighted by the patches' loads, less the axle's
        (the patches' own approaches, tens of um against the support's mm, are left out of it);
        Newton's method on the highest patch's penetration and the patches' approaches together
        (`_coupled_step`), with the last step on the traced values so the derivatives are those of
        the implicit solution;
      * creepages in each patch's own plane (axes x, e = (0, cos theta, s sin theta),
        n = (0, -s sin theta, cos theta)), from the wheel's material velocity at the patch, the
        rail at rest: v = v_centre + Omega x r, the axle spinning at Omega about its yawed and
        rolled axis, Omega = Omega_s (-psi, cos phi, sin phi) + (phi_dot, 0, psi_dot), the patch at
        r = (x_c, y_c, -rho) from the wheelset centre, y_c = s (b + lateral_k), rho = r0 + depth_k,
        x_c = -y_c psi + s r_k tan(gamma_k) psi (the patch leads its wheel's centre on a yawed
        wheelset: tens of mm in flange contact; CONTACT's patch positions on A-2.2 say so), r_k = r0 + delta_r_k the wheel's radius there,
        gamma_k the profile's own slope angle (theta_k less the wheel's roll):
            xi_x = (V - Omega_s r_k - psi_dot y_c) / V,
            xi_e = (v_y cos(theta) + s v_z sin(theta)) / V,
            spin = (psi_dot cos(theta) - s Omega_s sin(gamma_k)) / V
        (for the kinematically constrained wheel xi_e = v_y / (V cos theta): Knothe & Stichel
        2017, sec. 5.2; Shabana et al. 2008, ch. 5; the lead: Wickens 2003, ch. 2);
      * Kalker's coefficients per patch from its own ellipse (`creep_coefficients`), the creep
        law (`CREEP_LAWS`), and the patch's forces back in the track frame:
            F = (F_x, -s N sin(theta) + F_e cos(theta), N cos(theta) + s F_e sin(theta)),
            M = r x F + M_n n,  r = (0, y_c, -rho).
    """
    from ._creep import Creepages

    if creep_law not in CREEP_LAWS:
        raise ValueError(f"creep_law = {creep_law!r} is not allowed; choose one of {CREEP_LAWS}.")
    side = jnp.asarray([1.0, -1.0])[:, None]  # (2, 1): broadcast over the patch axis
    pts, rates = table(d, phi, rates=(d_rate, phi_rate))
    r0, b = table.radius, table.half_distance
    # each of the forces' components and Newton's residual would recompute the angles' sines
    cos_t, sin_t, cos_p, sin_p = _once((jnp.cos(pts.angle), jnp.sin(pts.angle), jnp.cos(phi)[..., None],
                                        jnp.sin(phi)[..., None]))
    # the profile's own slope angle at the patch, gamma = theta - phi (wheel frame): its sine and tangent
    sin_wheel = sin_t * cos_p - cos_t * sin_p
    tan_wheel = sin_wheel / (cos_t * cos_p + sin_t * sin_p)
    sin_wheel, tan_wheel = _once((sin_wheel, tan_wheel))
    pts, rates, sin_lead = _yawed(pts, rates, tan_wheel, yaw, yaw_rate, r0, b)
    kalker = kalker_at_abscissa(pts.kalker_abscissa, poisson_ratio)  # the patches' shapes: one lookup
    height_k, height_rate_k, sin_lead, kalker = _once((pts.height, rates.height, sin_lead, kalker))  # and the yaw lift
    pts = pts._replace(height=height_k)
    e_star = reduced_modulus(youngs_modulus, poisson_ratio)
    top = functools.reduce(jnp.maximum, _per_patch(pts.height))
    excess = top[..., None] - pts.height  # >= 0: how much lower each patch is than the highest
    y_c = side * (b + pts.lateral)
    rho = r0 + pts.depth
    V = speed
    psi_dot = yaw_rate[:, None, None]
    omega0 = V / r0 if spin is None else spin[:, None, None]

    r_wheel = r0 + pts.delta_r  # the wheel's radius at the patch: its distance from the axle's axis
    psi = yaw[:, None, None]
    # the patch ahead of (left wheel, yaw > 0) or behind its wheel's centre on a yawed wheelset
    lead = side * r_wheel * sin_lead
    x_c = -y_c * psi + lead
    roll_abs = (side * phi[..., None])  # the wheel's roll relative to the track plane (left side up)
    phid = roll_rate[:, None, None]

    def creepages(omega):
        # the wheel's material velocity at the patch, v_centre + Omega x r, with the spin about the
        # yawed and rolled axle, Omega = omega (-psi, cos(phi), sin(phi)) + (phi_dot, 0, psi_dot),
        # r = (x_c, y_c, -rho); the rail is at rest
        vx = V - omega * r_wheel - psi_dot * y_c
        vy = lateral_velocity[:, None, None] - omega * psi * rho + phid * rho + (omega * roll_abs + psi_dot) * x_c
        vz = vertical_velocity[..., None] + phid * y_c - omega * lead
        return Creepages(
            longitudinal=vx / V,
            lateral=(vy * cos_t + side * vz * sin_t) / V,
            spin=(psi_dot * cos_t - side * omega * sin_wheel) / V,
        )

    # affine in the spin: its value at rest and its rate, once (the spin-free creepages of the
    # normal solve and the torque-free spin's are then two multiply-adds)
    at_rest, per_spin = _once(jax.jvp(creepages, (jnp.zeros_like(omega0),), (jnp.ones_like(omega0),)))

    def creepages_at(omega):
        return jax.tree_util.tree_map(lambda a, r: a + omega * r, at_rest, per_spin)

    creep0 = creepages_at(omega0)

    if creep_law == "linear":
        c_vertical, alpha = _once(_linear_vertical(cos_t, sin_t, side, pts, creep0, youngs_modulus, poisson_ratio, kalker))

        def vertical(scaled):  # per patch (`_per_patch`)
            return sum(c * pow15(x) + a * x for c, a, x in zip(_per_patch(c_vertical), _per_patch(alpha), scaled))
    else:
        def vertical(scaled):
            scaled = jnp.stack(scaled, axis=-1)
            n = e_star * pow15(scaled)
            f, _ = _tangential(n, scaled, creep0, pts, youngs_modulus, poisson_ratio, friction, creep_law, kalker)
            return jnp.sum(n * cos_t + side * f.lateral * sin_t, axis=-1)

    rate = _once(cos_t / pts.approach_factor)

    def uncoupled(q):  # s0: the patches' approaches over kappa without their interaction
        return _approaches(q, excess, rate)

    # the support's deflection rate: the heights' rates weighted by the patches' loads at the guess
    k = stiffness
    a_static = top - height  # the highest patch's penetration if the rail did not deflect, m
    c_hertz = e_star * pow15(rate)  # N_k = c_hertz (penetration)^(3/2)
    c_top = _patch_sum(jnp.where(excess <= 0.0, c_hertz, 0.0))
    # x^(2/3) as cbrt(x)^2: XLA:CPU's float64 power is an exp of a log
    guess = jnp.where(a_static > 0, jnp.cbrt(k * jnp.maximum(a_static, 0.0) / c_top) ** 2, 0.0)
    load_w = c_hertz * pow15(jnp.maximum(guess[..., None] - excess, 0.0)) + jnp.where(excess <= 0.0, 1e-30, 0.0)
    w_rate = _patch_sum(load_w * height_rate_k) / _patch_sum(load_w) - height_rate
    a_track = a_static + damping * w_rate / k  # k (a_track - q) = Sum vertical(q)
    q0 = jnp.minimum(guess, jnp.maximum(a_track, 0.0))  # the start: the highest patch alone on the support
    # the patches' elastic interaction, its regularising areas those at the start, in units of
    # the patches' scaled approaches: T_kj = A_kj E* / kappa_k (`_coupled_residual`)
    area0 = pts.area_factor * jnp.stack(uncoupled(q0), axis=-1)
    interaction = _interaction(table.rail_bodies, x_c, y_c, rho, area0, e_star)
    interaction = _once(interaction * (e_star / pts.approach_factor)[..., :, None])

    def linearised(q, s, slope):
        # the support's balance at q with the approaches a Newton step from s as functions of q
        # (slope held), and its derivative along q: (f, df/dq, s(q), ds/dq)
        def both(x):
            sx = _coupled_step(uncoupled(x), s, interaction, slope)
            return k * (a_track - x) - vertical(sx), sx

        (f, sx), (df, dsx) = jax.jvp(both, (q,), (jnp.ones_like(q),))
        return f, df, sx, dsx

    def newton(_, q_s):
        # Newton's method on the penetration q and the approaches s together: q's step on the
        # balance, and s moved along its tangent by it
        q, s = q_s
        f, df, sx, dsx = linearised(q, s, _coupled_slope(uncoupled(q), s, interaction))
        dq = -f / df
        return q + dq, [jnp.maximum(x + dx * dq, 0.0) for x, dx in zip(sx, dsx)]

    q = jnp.where(a_track <= 0, a_track, q0)
    q, s = jax.lax.fori_loop(0, _NEWTON_STEPS, newton, jax.lax.stop_gradient((q, uncoupled(q))))
    q, s = jax.lax.stop_gradient((q, s))
    # the last, traced, step with both slopes held: the derivatives are those of the implicit
    # solution of the support's and the patches' balances
    f, df, sx, dsx = linearised(q, s, jax.lax.stop_gradient(_coupled_slope(uncoupled(q), s, interaction)))
    dq = -f / jax.lax.stop_gradient(df)
    q = q + dq
    scaled = jnp.stack([jnp.maximum(x + dx * dq, 0.0) for x, dx in zip(sx, jax.lax.stop_gradient(dsx))], axis=-1)
    normal = e_star * pow15(scaled)

    if spin is None:  # torque-free axle under linear creep: Sum f11 r (V - Omega r - psi_dot y_c) = 0
        _, coeff = _tangential(normal, scaled, creep0, pts, youngs_modulus, poisson_ratio, friction, "linear", kalker)
        f11 = coeff.f11
        both = lambda x: jnp.sum(_patch_sum(x), axis=-1)  # noqa: E731  (the patches and the sides)
        reg = 1e-12 * both(f11) + 1e-300
        num = both(f11 * r_wheel * (V - psi_dot * y_c)) + reg * V * r0
        den = both(f11 * r_wheel * r_wheel) + reg * r0 * r0
        omega = (num / den)[:, None, None]
    else:
        omega = omega0
    forces, coeff = _tangential(normal, scaled, creepages_at(omega), pts, youngs_modulus, poisson_ratio, friction, creep_law,
                                kalker)
    fx, fe, mn, normal = _once((forces.longitudinal, forces.lateral, forces.spin_moment, normal))  # not in each component
    fy = -side * normal * sin_t + fe * cos_t
    fz = normal * cos_t + side * fe * sin_t
    mx = y_c * fz + rho * fy
    my = -rho * fx - mn * side * sin_t
    mz = x_c * fy - y_c * fx + mn * cos_t
    force = jnp.stack([_patch_sum(fx), _patch_sum(fy), _patch_sum(fz)], axis=-1)
    moment = jnp.stack([_patch_sum(mx), _patch_sum(my), _patch_sum(mz)], axis=-1)
    ab = jax.lax.stop_gradient(pts.area_factor * scaled)  # a diagnostic: no derivative through sqrt at 0
    a_over_b = a_over_b_at_abscissa(jax.lax.stop_gradient(pts.kalker_abscissa))
    semi = jnp.stack([jnp.sqrt(ab * a_over_b), jnp.sqrt(ab / a_over_b)], axis=-1)
    return WheelContact(normal=normal, creep_longitudinal=fx, creep_lateral=fe, spin_moment=mn, force=force,
                        moment=moment, rail_deflection=top - height - q, semi_axes=semi, patches=pts)


RIGID_RAIL_STIFFNESS = 1.0e13
"""N/m: the rail support of a quasi-static contact case (`quasi_static_wheelset`): rigid for
practical purposes (a 10 kN load deflects it by 1 nm)."""


class WheelsetEquilibrium(NamedTuple):
    """A wheelset's quasi-static contact (`quasi_static_wheelset`), cases on the leading axis."""

    height: Float[Array, "n"]  # m, axle centre above the rails' datum
    roll: Float[Array, "n"]  # rad, left side up
    residual: Float[Array, "n"]  # N, largest remaining force imbalance
    contact: WheelContact  # the patches and forces, wheel axis (0 left, 1 right)
    u: Float[Array, "n"]  # m, lateral displacement (given, or solved with lateral_force)


def _bisect(f, lo, hi, iterations: int):
    """Root of a monotone scalar function f on [lo, hi] by bisection (either direction); the
    end nearer the root where f has no sign change there."""
    rising = f(hi) > f(lo)

    def step(_, ab):
        a, b = ab
        mid = 0.5 * (a + b)
        above = (f(mid) > 0) == rising  # the root lies below mid
        return jnp.where(above, a, mid), jnp.where(above, mid, b)

    a, b = jax.lax.fori_loop(0, iterations, step, (jnp.asarray(lo, dtype=float), jnp.asarray(hi, dtype=float)))
    return 0.5 * (a + b)


def quasi_static_wheelset(
    table: PatchTable,
    u,
    yaw,
    *,
    speed,
    spin,
    youngs_modulus,
    poisson_ratio,
    friction,
    creep_law: str = "linear",
    wheel_loads=None,
    axle_load=None,
    lateral_force=None,
    gauge=None,
    iterations: int = 16,
    newton_steps: int = 6,
) -> WheelsetEquilibrium:
    """The quasi-static contact of a wheelset on rigid, level rails, at yaw angles `yaw` (rad)
    relative to the track, rolling at `speed` (m/s) with axle spin `spin` (rad/s).

    Its height and roll are solved so that either
      * wheel_loads = (Q_l, Q_r) (N): each wheel's vertical force is its load, at the given
        lateral displacements u (m, left +) (CONTACT's convention for the Manchester benchmark:
        the roll is what it takes, and the wheelset is held against the moment that implies), or
      * axle_load = W (N): the wheels carry W together and the contact forces put no roll moment
        on the wheelset about its centre (a free wheelset on its rails), at the given u; with
        lateral_force = H (N, applied at the axle centre, left +) the displacement is solved too,
        so that the contact forces balance H (u is then ignored): the wheelset pressed
        laterally, whose lateral forces transfer load between its wheels.
    Nested bisections, each on a quantity monotone in its unknown (the height for the total
    vertical force, the roll for the load difference (wheel_loads) or the roll moment
    (axle_load), and u for the lateral balance; `iterations` halvings each: to about 1 um and
    1e-5 rad), then `newton_steps` of Newton's method on all unknowns together from there.
    `residual` reports the largest remaining imbalance (N): a free wheelset far into
    flange contact at a given u may have no equilibrium (its lateral forces lift the other wheel).
    """
    if (wheel_loads is None) == (axle_load is None):
        raise ValueError("give exactly one of wheel_loads=(Q_l, Q_r) and axle_load=W")
    if lateral_force is not None and axle_load is None:
        raise ValueError("lateral_force needs axle_load (the wheelset free to roll on its rails)")
    u = jnp.atleast_1d(jnp.asarray(u, dtype=float))
    shape = u.shape if lateral_force is None else jnp.shape(jnp.atleast_1d(lateral_force))
    u = jnp.broadcast_to(u, shape)
    yaw = jnp.broadcast_to(jnp.asarray(yaw, dtype=float), shape)
    spin = jnp.broadcast_to(jnp.asarray(spin, dtype=float), shape)
    push = jnp.zeros(shape) if lateral_force is None else jnp.broadcast_to(jnp.asarray(lateral_force, dtype=float), shape)
    g = table.nominal_gauge if gauge is None else gauge
    side = jnp.asarray([1.0, -1.0])
    zeros2, zeros = jnp.zeros((1, 2)), jnp.zeros(1)
    total = jnp.sum(jnp.asarray(wheel_loads, dtype=float)) if axle_load is None else jnp.asarray(axle_load, dtype=float)
    split = 0.0 if wheel_loads is None else wheel_loads[0] - wheel_loads[1]

    def solve(z, phi, ui, yi, si):  # one case
        d = side * ui - 0.5 * (g - table.nominal_gauge)
        return wheelset_patch_contact(
            table, d[None], (side * phi)[None], jnp.broadcast_to(z, (1, 2)), d_rate=zeros2, phi_rate=zeros2,
            height_rate=zeros2, speed=speed, lateral_velocity=zeros, vertical_velocity=zeros2, roll_rate=zeros,
            yaw=yi[None], yaw_rate=zeros, stiffness=jnp.full((1, 2), RIGID_RAIL_STIFFNESS), damping=0.0,
            youngs_modulus=youngs_modulus, poisson_ratio=poisson_ratio, friction=friction, creep_law=creep_law,
            spin=si[None])

    def height_for(phi, ui, yi, si):  # the height at which the wheels carry the total load
        d = side * ui - 0.5 * (g - table.nominal_gauge)
        top = jnp.maximum(jnp.max(table(d[0], phi).height), jnp.max(table(d[1], -phi).height))
        # the yaw raises a patch by under a mm (`_yawed`): the bracket reaches above the rigid top
        return _bisect(lambda z: solve(z, phi, ui, yi, si).force[0, :, 2].sum() - total, top - 0.003, top + 0.001,
                       iterations)

    def balance(phi, ui, yi, si):  # the roll's condition at the height that carries the load
        c = solve(height_for(phi, ui, yi, si), phi, ui, yi, si)
        if wheel_loads is not None:
            return c.force[0, 0, 2] - c.force[0, 1, 2] - split
        return c.moment[0, :, 0].sum() / table.half_distance

    def roll_for(ui, yi, si):
        return _bisect(lambda phi: balance(phi, ui, yi, si), table.phi0, -table.phi0, iterations)

    def one(ui, yi, si, hi):
        if lateral_force is not None:
            def lateral(uu):
                phi = roll_for(uu, yi, si)
                return solve(height_for(phi, uu, yi, si), phi, uu, yi, si).force[0, :, 1].sum() + hi
            ui = _bisect(lateral, -0.014, 0.014, iterations + 2)
        phi = roll_for(ui, yi, si)
        z = height_for(phi, ui, yi, si)

        def residual(x):
            c = solve(x[0], x[1], x[2], yi, si)
            fz = c.force[0, :, 2]
            r = [fz.sum() - total,
                 c.moment[0, :, 0].sum() / table.half_distance if wheel_loads is None else fz[0] - fz[1] - split]
            if lateral_force is not None:
                r.append(c.force[0, :, 1].sum() + hi)
            return jnp.stack(r)

        free = 3 if lateral_force is not None else 2

        def newton(_, x):
            J = jax.jacfwd(residual)(x)[:, :free]
            dx = jnp.linalg.solve(J, -residual(x))
            return x.at[:free].add(jnp.where(jnp.all(jnp.isfinite(dx)), dx, 0.0))

        x = jax.lax.fori_loop(0, newton_steps, newton, jnp.stack([z, phi, ui]))
        c = solve(x[0], x[1], x[2], yi, si)
        return x[0], x[1], x[2], jnp.max(jnp.abs(residual(x))), jax.tree_util.tree_map(lambda a: a[0], c)

    z, phi, uu, res, contact = jax.vmap(one)(u, yaw, spin, push)
    return WheelsetEquilibrium(height=z, roll=phi, residual=res, contact=contact, u=uu)
