"""The patches of rails given as cross-sections, tabulated for the dynamics (inside `jax.jit`).

`SectionContact` (`_sections_contact.py`) finds a wheel's candidate patches on the rail heads of
a station in numpy. The equations of motion need them at every step and at any x, so
`SectionPatchTable` holds each side's patches on nodes (x_k, phi_i, d_j), x_k the rail's
stations, and interpolates them inside a trace. The left and the right rail differ in a turnout
(at the UK crossing the crossing lies under the right wheel, the opposite stock rail and its
check rail under the left one): each side has its own stations and values.

Geometry and fields: the multi-point tier's (`_patches.py`, `PATCH_FIELDS`), per patch
p = head x zone (head 0 on the field side, zone 0 the tread, zone 1 the flange; P = 4 for two
heads and one split), each side in its own frame (d towards its rail, phi its roll towards the
side). d = s_j u - (G - G0) / 2 as in the multi-point tier: a gauge deviation moves each rail by
half of it, G0 = `nominal_gauge` (the sections' own placement).

Interpolation (the node values with their PCHIP slopes in (d, phi); the slopes in x are
computed at each lookup from the neighbouring stations):
  * in (d, phi), per station: the multi-point tier's bicubic Hermite (`PatchTable`) with
    monotone node slopes (PCHIP: Fritsch & Carlson 1980, with SciPy's end formula; the cross
    derivative the PCHIP slope along phi of the PCHIP slopes along d), held at the nodes beside
    the values (`_node_slopes`: four numbers a node), so a lookup reads its cell's four corners
    per station: the same numbers as the plain table's precomputed coefficients, so sections
    that all hold one profile give the plain tier's patches;
  * in x: a cubic Hermite between stations x_k and x_k+1, its node slopes van Albada's
    (van Albada, van Leer & Roberts 1982) from the two neighbouring secants delta_a, delta_b,
        m = (delta_a delta_b (delta_a + delta_b)) / (delta_a^2 + delta_b^2)   (0 where both vanish),
    a smooth function of the node values (unlike PCHIP's harmonic mean, whose derivative jumps
    where a secant changes sign): the interpolant is C1 in x and, being a fixed smooth function
    of the stations' C1 functions of (d, phi), C1 in d and phi too. |m| <= 1.21 max(|delta_a|,
    |delta_b|), m = 0 at an extremum of the station values, and m / delta lies within
    Fritsch-Carlson's region of monotonicity (<= 3): no overshoot between stations (a nose does
    not rise above both neighbouring stations; a patch field that jumps between two stations is
    a monotone ramp). The first and last station's slopes are 0, so the continuation outside
    the stations (each end station's values) joins C1.
Rates: the forward-mode derivative of the lookup along (dx/dt, dd/dt, dphi/dt) = (V, d_rate,
phi_rate): the wheel moves along x at V, so the rates hold the term V d(field)/dx.

Absent patches (a head that a station does not hold: no nose before it rises out of the
flangeway, no switch rail before it appears) carry, at each node, the fields of the same wheel
zone on the station's first present head with the height `ABSENT_DROP` below the node's highest
patch (never touching: the approaches are some 0.1 mm), not `ABSENT_HEIGHT` (-1 m) and no NaN:
between a station without the head and one with it the height then changes by mm, not by a
metre, and its monotone interpolation stays far below. The approach and area factors are floored
at `FACTOR_FLOOR` in the lookup (a factor interpolated between two stations stays positive).

The two-point onset (the margins of Omega as the paper defines it, each wheel in one-point
contact on its running surface). A patch is on a flank where its contact angle (side frame, the
rail's slope at the patch, roll included) exceeds `FLANK_ANGLE`, 45 degrees: its normal force
pushes the wheel more sideways than it carries it (tan(theta) > 1). That is the flange on a
running rail's gauge face, on a switch rail, a wing rail or a nose flank; a patch below 45
degrees is running surface on whichever head and wheel zone it lies, so a tread-to-tread
transfer (stock -> switch rail, wing rail -> nose) is no exit, nor is the flange root on a
rounded corner (the UK crossing's 56E1 sections hold the centred S1002 wheel at its flange
root, 12 degrees, in the wheel's flange zone: the zone alone would call the centred wheel out
of Omega). The onset d*(x_k) per station is the displacement nearest d = 0 at which the highest
flank patch's touch height reaches the highest running patch's (the wheel rigid, at phi = 0 on
the node grid, linear between the d nodes): two-point contact with a flank patch. The check
rail faces the flange back (guidance): its lateral clearance at d = 0 (`check_rail_clearance`,
the wheel's measuring circle at the rail's top) on its stations, interpolated in x as above,
reported separately.

Sizes (float64, 8 bytes a number; n_x x n_phi x n_d x 4 x P x 10 per side: each node's value
and three slopes): the UK crossing's 148 stations on the default grid (9 rolls +-20 mrad at 5
mrad, 211 displacements -26 .. 16 mm at 0.2 mm, P = 4) hold 45e6 numbers, 360 MB, on the right
(crossing) side; the default turnout as built (158 stations on the right), 389 MB in all. The
slopes held beside the values (4x the memory of the values alone) make a lookup read its cell's
corners instead of a 4 x 4 window per station and compute the slopes there: the coach's right-hand
side on the default turnout as built costs 4.6x the plain multi-point tier's, against 12.7x with
the slopes computed per lookup (benchmarks/turnout_as_built.py). Memory is flat in the number of
realisations: the random gauge moves d, not the table. Building costs a `SectionContact` search
per station and node, about 6 s per station on one core on the default grid searched along x
(0.4 s in the plane of x alone); stations whose profile and neighbours' profiles equal another
station's are computed once.
"""

from __future__ import annotations

import math
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..track._sections import SectionRail
from ._patches import PATCH_FIELDS, PatchPoints
from ._profile_geometry import DEFAULT_SMOOTHING, FLANGE_BACK_SPACING, HALF_CONTACT_DISTANCE, NOMINAL_RADIUS
from ._profiles import WheelProfile, s1002
from ._sections_contact import (
    ABSENT_HEIGHT,
    N_HEADS,
    SectionContact,
    check_rail_clearance,
    contact_search_along_x,
    section_wheel,
)

ABSENT_DROP = 0.030
"""m: an absent patch's height below the highest patch of its node (module docstring)."""
FACTOR_FLOOR = 1.0e-3
"""Floor of the interpolated approach factor (m^(1/3); S1002 on 60E1's are 0.5-1) and, in m^(2/3)
scaled alike, of the area factor: a factor interpolated between stations stays positive."""
FLANK_ANGLE = math.pi / 4
"""rad: a patch whose contact angle exceeds this is on a flank (module docstring)."""
ALONG_X_HALF_LENGTH = 0.008
"""m: half the x window of the search along x (`contact_search_along_x`)."""
SIDES = ("left", "right")
_NF = len(PATCH_FIELDS)
_F = {name: i for i, name in enumerate(PATCH_FIELDS)}


# --------------------------------------------------------------------------- interpolation
def _pchip_nodes(v: np.ndarray, axis: int) -> np.ndarray:
    """PCHIP node slopes times the node spacing along `axis` of a uniform grid (SciPy's
    `PchipInterpolator`: the weighted harmonic mean of the two secants inside, its three-point
    formula at the two ends: the slopes a 4-node window around each cell gives there)."""
    v = np.moveaxis(v, axis, 0)
    dlt = v[1:] - v[:-1]
    a, b = dlt[:-1], dlt[1:]
    same = (a * b) > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        inner = np.where(same, 2.0 * a * b / np.where(same, a + b, 1.0), 0.0)

    def end(d0, d1):
        e = 1.5 * d0 - 0.5 * d1
        e = np.where(np.sign(e) != np.sign(d0), 0.0, e)
        return np.where((np.sign(d0) != np.sign(d1)) & (np.abs(e) > np.abs(3.0 * d0)), 3.0 * d0, e)

    m = np.concatenate([end(dlt[0], dlt[1])[None], inner, end(dlt[-1], dlt[-2])[None]])
    return np.moveaxis(m, 0, axis)


def _node_slopes(values: np.ndarray) -> np.ndarray:
    """(nx, nphi, nd, C) node values -> (nx, nphi, nd, 4, C): value, PCHIP slope along d, along
    phi, and the slope along phi of the slopes along d (the cross derivative), each per cell (the
    module docstring's bicubic Hermite per station)."""
    md = _pchip_nodes(values, 2)
    return np.stack([values, md, _pchip_nodes(values, 1), _pchip_nodes(md, 1)], axis=3)


def _hermite(t):
    """Cubic Hermite basis at t: (value at 0, slope at 0, value at 1, slope at 1) weights."""
    t2, t3 = t * t, t * t * t
    return 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2


def _van_albada(a, b):
    """van Albada's node slope from the secants a, b either side (module docstring)."""
    num = a * b * (a + b)
    den = a * a + b * b
    ok = den > 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def _grid_cell(v, v0: float, h: float, n: int):
    """Cell index and local coordinate of v on a uniform grid (clamped: `_profile_geometry._cell`)."""
    r = (jnp.clip(v, v0, v0 + h * (n - 1)) - v0) / h
    i = jnp.clip(jnp.floor(r), 0, n - 2).astype(jnp.int32)
    return i, r - i


class SideTable(eqx.Module):
    """One side's tabulated patches: node values over (x stations, phi, d), and its onset and
    check-rail clearance along x (module docstring). Fields in SI units."""

    values: Float[Array, "nx nphi nd 4 C"]  # node value and its slopes along d, phi, both; C = P * len(PATCH_FIELDS), patch-major
    x: Float[Array, "nx"]  # m, stations in the track's x
    onset: Float[Array, "nx"]  # m, the two-point onset d* at each station
    check_x: Float[Array, "nc"]  # m, the check rail's stations in the track's x (one dummy where none)
    check_clearance: Float[Array, "nc"]  # m, the flange back's clearance to it at d = 0 (NO_CHECK where none)
    d0: float = eqx.field(static=True)
    d_step: float = eqx.field(static=True)
    n_d: int = eqx.field(static=True)
    phi0: float = eqx.field(static=True)
    phi_step: float = eqx.field(static=True)
    n_phi: int = eqx.field(static=True)
    n_patches: int = eqx.field(static=True)
    has_check_rail: bool = eqx.field(static=True)

    def lookup(self, x, d, phi) -> Float[Array, "... C"]:
        """The fields (..., C) at track positions x (m), displacements d (m), rolls phi (rad)
        (broadcast shapes), interpolated as the module docstring says."""
        x, d, phi = jnp.broadcast_arrays(jnp.asarray(x, float), jnp.asarray(d, float), jnp.asarray(phi, float))
        i, t = _grid_cell(d, self.d0, self.d_step, self.n_d)
        j, s = _grid_cell(phi, self.phi0, self.phi_step, self.n_phi)
        nx = self.x.shape[0]
        if nx == 1:
            k = jnp.zeros(x.shape, jnp.int32)
            kw = jnp.zeros(x.shape + (1,), jnp.int32)
        else:
            xc = jnp.clip(x, self.x[0], self.x[-1])
            k = jnp.clip(jnp.searchsorted(self.x, xc, side="right") - 1, 0, nx - 2).astype(jnp.int32)
            kw = jnp.clip(k[..., None] - 1 + jnp.arange(4), 0, nx - 1)
        two = jnp.arange(2)
        jw = (j[..., None] + two)[..., None, :, None]
        iw = (i[..., None] + two)[..., None, None, :]
        # per station: bicubic Hermite in (d, phi) from the cell's corners, their PCHIP node slopes
        # (`_node_slopes`, precomputed at the build)
        win = self.values[kw[..., :, None, None], jw, iw]  # (..., K, 2 phi, 2 d, 4, C)
        f, fd, fp, fdp = (win[..., q, :] for q in range(4))  # (..., K, 2, 2, C)
        # weights broadcast over (station, corner, C)
        wt = [a[..., None, None, None] for a in _hermite(t)]
        ws = [a[..., None, None] for a in _hermite(s)]

        def along_d(g, slope):  # (..., K, 2 phi, 2 d, C) -> (..., K, 2 phi, C)
            return wt[0] * g[..., 0, :] + wt[1] * slope[..., 0, :] + wt[2] * g[..., 1, :] + wt[3] * slope[..., 1, :]

        g0 = along_d(f, fd)  # the values at phi's two corners
        g1 = along_d(fp, fdp)  # their phi-slopes
        station = ws[0] * g0[..., 0, :] + ws[1] * g1[..., 0, :] + ws[2] * g0[..., 1, :] + ws[3] * g1[..., 1, :]  # (..., K, C)
        if nx == 1:
            return station[..., 0, :]
        xs = self.x[kw]  # (..., 4)
        hk = xs[..., 2] - xs[..., 1]
        tx = (jnp.clip(x, self.x[0], self.x[-1]) - xs[..., 1]) / hk
        # the window kw = (k-1, k, k+1, k+2) clipped: at the ends the neighbour is the station itself
        lo_end = (k == 0)[..., None]
        hi_end = (k == nx - 2)[..., None]

        def secant(a, b):
            h = xs[..., b] - xs[..., a]
            ok = h > 0
            return jnp.where(ok[..., None], (station[..., b, :] - station[..., a, :]) / jnp.where(ok, h, 1.0)[..., None], 0.0)

        s01, s12, s23 = secant(0, 1), secant(1, 2), secant(2, 3)
        m1 = jnp.where(lo_end, 0.0, _van_albada(s01, s12))
        m2 = jnp.where(hi_end, 0.0, _van_albada(s12, s23))
        h00, h10, h01, h11 = (a[..., None] for a in _hermite(tx))
        return h00 * station[..., 1, :] + h10 * hk[..., None] * m1 + h01 * station[..., 2, :] + h11 * hk[..., None] * m2

    def along_x(self, values, xs, x):
        """A field given at stations xs (n,) interpolated at x (m) as the patches are in x."""
        n = xs.shape[0]
        if n == 1:
            return jnp.broadcast_to(values[0], jnp.shape(x))
        xc = jnp.clip(x, xs[0], xs[-1])
        k = jnp.clip(jnp.searchsorted(xs, xc, side="right") - 1, 0, n - 2)
        kw = jnp.clip(k[..., None] - 1 + jnp.arange(4), 0, n - 1)
        xw, vw = xs[kw], values[kw]

        def secant(a, b):
            h = xw[..., b] - xw[..., a]
            ok = h > 0
            return jnp.where(ok, (vw[..., b] - vw[..., a]) / jnp.where(ok, h, 1.0), 0.0)

        hk = xw[..., 2] - xw[..., 1]
        tx = (xc - xw[..., 1]) / hk
        m1 = jnp.where(k == 0, 0.0, _van_albada(secant(0, 1), secant(1, 2)))
        m2 = jnp.where(k == n - 2, 0.0, _van_albada(secant(1, 2), secant(2, 3)))
        h00, h10, h01, h11 = _hermite(tx)
        return h00 * vw[..., 1] + h10 * hk * m1 + h01 * vw[..., 2] + h11 * hk * m2


class SectionPatchTable(eqx.Module):
    """Each side's candidate patches on rails given as cross-sections, tabulated over (x, phi,
    d) and interpolated C1 inside a trace (module docstring).

    Build with `SectionPatchTable.build(left, right, ...)`. `table.at(x_ws, speed)` binds the
    wheelsets' positions: the bound table is called as the multi-point tier's `PatchTable`
    (`wheelset_patch_contact` takes it unchanged). `datum` per side: (height h0 (m), contact angle
    (rad), approach factor (m^(1/3))) of the centred wheel's highest patch at the side's datum
    station (the plain rail where the sections begin): the static reference of the dynamics.
    """

    left: SideTable
    right: SideTable
    datum: tuple = eqx.field(static=True)  # ((h0, theta0, kappa0) left, (...) right)
    nominal_gauge: float = eqx.field(static=True)
    radius: float = eqx.field(static=True)
    half_distance: float = eqx.field(static=True)
    flange_back_spacing: float = eqx.field(static=True)
    n_zones: int = eqx.field(static=True)
    splits: tuple = eqx.field(static=True)
    description: str = eqx.field(static=True, default="")

    @property
    def n_patches(self) -> int:
        return self.left.n_patches

    @property
    def sides(self) -> tuple:
        return (self.left, self.right)

    @property
    def rail_bodies(self) -> tuple:
        """The rail body of each patch (p = head x zone: its head's slot) for the patches'
        elastic interaction (`_patches._interaction`): the zones of one head share a rail."""
        return tuple(p // self.n_zones for p in range(self.n_patches))

    @property
    def nbytes(self) -> int:
        """Bytes held by the node values of both sides."""
        return int(sum(s.values.size * s.values.dtype.itemsize for s in self.sides))

    @staticmethod
    def is_flank(angle):
        """Whether patches of contact angle `angle` (rad, side frame) are on a flank (module docstring)."""
        return jnp.abs(angle) > FLANK_ANGLE

    @classmethod
    def build(
        cls,
        left: SectionRail,
        right: SectionRail,
        *,
        check_left: SectionRail | None = None,
        check_right: SectionRail | None = None,
        wheel: WheelProfile | None = None,
        x_offset: float = 0.0,
        x_range: tuple | None = None,
        d_range: tuple = (-0.026, 0.016),
        d_step: float = 2.0e-4,
        roll_max: float = 0.02,
        roll_step: float = 5.0e-3,
        smoothing: float = DEFAULT_SMOOTHING,
        along_x: bool = True,
        n_heads: int = N_HEADS,
        nominal_gauge: float = 1.435,
        radius: float = NOMINAL_RADIUS,
        half_distance: float = HALF_CONTACT_DISTANCE,
        flange_back_spacing: float = FLANGE_BACK_SPACING,
        wheel_step: float = 1.0e-4,
    ) -> "SectionPatchTable":
        """Tabulate both sides' patches (numpy, outside any trace).

        **Arguments** (SI units):
          * left, right: the running rails under the left and right wheel (`SectionRail`, kind
            "running"), each placed in its own side frame; check_left / check_right: a check
            rail (kind "check") in the frame of that side's running rail, facing that wheel's
            flange back;
          * wheel (default S1002) on an axle of `radius` r0, `half_distance` b, flange backs
            `flange_back_spacing` apart (the vehicle's r0 and b: `build_sections_contact`);
          * x_offset (m): the track position of the sections' x = 0 (track x = x_offset + x);
            x_range (lo, hi) (m, sections' x): tabulate only the stations within it (outside,
            the end stations' values hold); default all;
          * d_range, d_step (m), roll_max, roll_step (rad): the node grid (d = 0 and phi = 0
            must be nodes; at least 4 nodes each way); smoothing (m): the multi-point tier's
            Gaussian smoothing of every field but the height along d (and smoothing / r0 along
            phi), per station; along_x: each patch's touch height searched along x around the
            station (`contact_search_along_x`, +-`ALONG_X_HALF_LENGTH`), else in its plane;
          * n_heads: rail heads per rail (P = n_heads x zones); nominal_gauge G0 (m).
        """
        for name, rail, kind in (("left", left, "running"), ("right", right, "running"),
                                 ("check_left", check_left, "check"), ("check_right", check_right, "check")):
            if rail is None and kind == "check":
                continue
            if not isinstance(rail, SectionRail):
                raise TypeError(f"{name} must be a railjax.track.SectionRail, got {type(rail).__name__}")
            if rail.kind != kind:
                raise ValueError(f"{name} = {rail.name!r} of kind {rail.kind!r} is not allowed; {name} must be a "
                                 f"{kind!r} rail")
        for name, v, lo, hi in (("d_step", d_step, 1e-5, 2e-3), ("roll_step", roll_step, 1e-4, 0.02),
                                ("roll_max", roll_max, 1e-3, 0.1), ("smoothing", smoothing, 0.0, 2e-3),
                                ("nominal_gauge", nominal_gauge, 1.0, 1.7)):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} = {v!r} is not allowed; it must lie in [{lo:g}, {hi:g}] (SI units)")
        if not (math.isfinite(x_offset) and abs(x_offset) < 1e5):
            raise ValueError(f"x_offset = {x_offset!r} m is not allowed; give a finite track position (|x| < 100 km)")
        n_d = int(round((d_range[1] - d_range[0]) / d_step)) + 1
        dd = d_range[0] + d_step * np.arange(n_d)
        n_phi = 2 * int(round(roll_max / roll_step)) + 1
        pp = -roll_max + roll_step * np.arange(n_phi)
        i0, j0 = int(np.argmin(np.abs(dd))), int(np.argmin(np.abs(pp)))
        if abs(dd[i0]) > 1e-12 or n_d < 4 or n_phi < 5:
            raise ValueError(f"d_range = {d_range} with d_step = {d_step} and roll_max = {roll_max} with roll_step = "
                             f"{roll_step} are not allowed; d = 0 must be a node and the grid needs at least 4 "
                             "displacements and 5 rolls")
        wheel_kw = dict(radius=radius, half_distance=half_distance, flange_back_spacing=flange_back_spacing,
                        wheel_step=wheel_step)
        prof = s1002() if wheel is None else wheel
        sides, datums, splits = [], [], None
        for rail, check in ((left, check_left), (right, check_right)):
            contact = SectionContact.build(rail, prof, n_heads=n_heads, d_range=d_range, splits=splits, **wheel_kw)
            splits = contact.splits  # one split for both sides: the first side's (the wheel's property)
            xs = rail.x if x_range is None else rail.x[(rail.x >= x_range[0]) & (rail.x <= x_range[1])]
            if xs.size == 0:
                raise ValueError(f"x_range = {x_range} m is not allowed for rail {rail.name!r}: no station lies in it "
                                 f"(its stations span {rail.x[0]:.6g} .. {rail.x[-1]:.6g} m)")
            values = _tabulate_rail(contact, rail, xs, dd, pp, along_x, smoothing, radius, d_step, roll_step)
            datum_nodes = _tabulate_rail(contact, rail, rail.x[:1], dd, pp, False, smoothing, radius, d_step, roll_step)[0]
            top = int(np.argmax(datum_nodes[j0, i0, :, _F["height"]]))
            datums.append(tuple(float(datum_nodes[j0, i0, top, _F[f]]) for f in ("height", "angle", "approach_factor")))
            onset = _onset(values[:, j0], dd)
            if check is not None:
                sw = section_wheel(prof, **wheel_kw)
                surf = check.surface()
                cx = check.x
                cc = np.array([check_rail_clearance(surf, sw, prof.flange_back, float(x), [0.0]).clearance[0] for x in cx])
                cc = np.where(np.isfinite(cc), cc, NO_CHECK)
            else:
                cx, cc = np.zeros(1), np.full(1, NO_CHECK)
            sides.append(SideTable(
                values=jnp.asarray(_node_slopes(values.reshape(values.shape[:3] + (-1,)))), x=jnp.asarray(xs + x_offset),
                onset=jnp.asarray(onset), check_x=jnp.asarray(cx + x_offset), check_clearance=jnp.asarray(cc),
                d0=float(dd[0]), d_step=float(d_step), n_d=n_d, phi0=float(pp[0]), phi_step=float(roll_step),
                n_phi=n_phi, n_patches=contact.n_patches, has_check_rail=check is not None))
        nz = len(splits) + 1
        return cls(left=sides[0], right=sides[1], datum=tuple(datums), nominal_gauge=float(nominal_gauge),
                   radius=float(radius), half_distance=float(half_distance),
                   flange_back_spacing=float(flange_back_spacing), n_zones=nz, splits=tuple(splits),
                   description=f"{prof.name}: left {left.name} ({sides[0].x.size} stations), right {right.name} "
                               f"({sides[1].x.size} stations), x offset {x_offset:g} m, "
                               f"{n_phi} x {n_d} (phi, d) nodes, along_x={along_x}")

    def at(self, x_ws, speed=0.0) -> "BoundSectionTable":
        """The table at the wheelsets' track positions x_ws (m, (w,)), moving along x at `speed`
        (m/s): called as `PatchTable` (d and phi (w, 2), side axis last)."""
        return BoundSectionTable(self, jnp.asarray(x_ws, float), jnp.asarray(speed, float))

    def side_patches(self, side: int, x, d, phi) -> PatchPoints:
        """One side's patches (0 left, 1 right) at track positions x, d, phi (broadcast)."""
        tab = self.sides[side]
        out = tab.lookup(x, d, phi)
        out = out.reshape(out.shape[:-1] + (tab.n_patches, _NF))
        out = out.at[..., _F["approach_factor"]].max(FACTOR_FLOOR).at[..., _F["area_factor"]].max(FACTOR_FLOOR ** 2)
        return PatchPoints(*jnp.moveaxis(out, -1, 0))

    def onset(self, x) -> Float[Array, "... 2"]:
        """The two-point onset d*(x) of each side (m, displacement towards its rail): (..., 2)."""
        return jnp.stack([s.along_x(s.onset, s.x, x) for s in self.sides], axis=-1)

    def check_clearance(self, x) -> Float[Array, "... 2"]:
        """The flange back's clearance to each side's check rail at d = 0 (m; `NO_CHECK` where
        that side has none): (..., 2), left and right side."""
        return jnp.stack([s.along_x(s.check_clearance, s.check_x, x) if s.has_check_rail
                          else jnp.full(jnp.shape(x), NO_CHECK) for s in self.sides], axis=-1)


NO_CHECK = 1.0
"""m: the check-rail clearance of a side without a check rail (never limiting; the Track's)."""


class BoundSectionTable(eqx.Module):
    """A `SectionPatchTable` at the wheelsets' positions: `PatchTable`'s call (module docstring)."""

    table: SectionPatchTable
    x: Float[Array, "w"]
    speed: Float[Array, ""]

    @property
    def radius(self) -> float:
        return self.table.radius

    @property
    def half_distance(self) -> float:
        return self.table.half_distance

    @property
    def nominal_gauge(self) -> float:
        return self.table.nominal_gauge

    @property
    def rail_bodies(self) -> tuple:
        return self.table.rail_bodies

    def __call__(self, d, phi, rates=None):
        """Patches (w, 2, P) at d, phi (w, 2) (m, rad; side axis last: 0 left, 1 right); with
        rates = (dd/dt, dphi/dt), also their rates, x moving at `speed` (a pair of PatchPoints)."""
        d = jnp.asarray(d, float)
        phi = jnp.asarray(phi, float)
        x = jnp.broadcast_to(self.x[..., None], jnp.broadcast_shapes(d.shape, phi.shape))

        def both(x, d, phi):
            sides = [self.table.side_patches(k, x[..., k], d[..., k], phi[..., k]) for k in range(2)]
            return PatchPoints(*(jnp.stack([a, b], axis=-2) for a, b in zip(*sides)))

        d, phi = jnp.broadcast_arrays(d, phi)
        if rates is None:
            return both(x, d, phi)
        tangents = (jnp.broadcast_to(self.speed, x.shape), jnp.broadcast_to(rates[0], d.shape),
                    jnp.broadcast_to(rates[1], d.shape))
        return jax.jvp(both, (x, d, phi), tangents)


# ----------------------------------------------------------------------------- tabulation
def _same_profile(a, b) -> bool:
    return a is b or (np.array_equal(a.y, b.y) and np.array_equal(a.z, b.z))


def _tabulate_rail(contact: SectionContact, rail: SectionRail, xs, dd, pp, along_x, smoothing, radius, d_step,
                   roll_step) -> np.ndarray:
    """Node values (n_x, n_phi, n_d, P, F) of one rail at stations xs (module docstring): each
    station's heads in the patch slots that keep them from station to station (`_head_slots`),
    absent patches filled, smoothed per station. A station whose profile equals its neighbours'
    (so the rail is prismatic over the search window) is searched in its plane, once per profile."""
    P_, D_ = np.meshgrid(pp, dd, indexing="ij")
    out = np.empty((len(xs), pp.size, dd.size, contact.n_patches, _NF))
    idx = {float(x): k for k, x in enumerate(rail.x)}
    slots = _head_slots(contact)
    cache: list = []
    for n, x in enumerate(xs):
        k = idx[float(x)]
        prof = rail.profiles[k]
        near = [q for q in range(rail.n_stations) if abs(rail.x[q] - x) <= 2 * ALONG_X_HALF_LENGTH]
        prismatic = all(_same_profile(rail.profiles[q], prof) for q in
                        set(near) | {max(k - 1, 0), min(k + 1, rail.n_stations - 1)})
        f = next((v for p, v in cache if _same_profile(p, prof)), None) if prismatic else None
        if f is None:
            if along_x and not prismatic:
                found = contact_search_along_x(contact, float(x), D_.ravel(), P_.ravel(), half_length=ALONG_X_HALF_LENGTH)
                pts = found.patches.points._replace(height=found.height)
            else:
                pts = contact.patches(float(x), D_.ravel(), P_.ravel()).points
            f = np.stack(pts, axis=-1).reshape(pp.size, dd.size, contact.n_patches, _NF)
            if prismatic:
                cache.append((prof, f))
        f = _in_slots(f, slots[k], contact.n_zones)
        f = _fill_absent(f, contact.n_zones)
        if smoothing > 0:
            from scipy.ndimage import gaussian_filter1d

            sm = gaussian_filter1d(f, sigma=0.5 * smoothing / d_step, axis=1, mode="nearest")
            sm = gaussian_filter1d(sm, sigma=0.5 * smoothing / radius / roll_step, axis=0, mode="nearest")
            sm[..., _F["height"]] = f[..., _F["height"]]
            f = sm
        out[n] = f
    return out


def _head_slots(contact: SectionContact) -> list[tuple]:
    """Per station of the contact's rail, the head (index in the station's heads, field side
    first; -1: none) in each patch slot, so that a slot holds one physical head from station to
    station: where a station has fewer heads than its neighbour (the switch rail alone where the
    stock rail has left the wheel, the nose alone where the wing rail has), or a head appears
    (the switch rail at the toe, the nose at its tip), each head takes the slot of the previous
    station's head nearest it laterally (the mid-point of its run, eta): the assignment with the
    least total lateral move. Without it a head would change slot where the count changes, and
    the interpolation in x between the two stations would blend the loaded head with an absent
    one (the wheel dropping by some of `ABSENT_DROP`)."""
    import itertools

    n_slots = contact.n_heads
    out, prev = [], [None] * n_slots
    for heads in contact.station_heads:
        pos = [0.5 * (float(h.eta[0]) + float(h.eta[-1])) for h in heads]
        best, best_cost = None, math.inf
        for perm in itertools.permutations(range(n_slots), len(heads)):  # perm[j]: the slot of head j
            # a head in a slot that held none costs more than any move: a head follows one where it can
            cost = sum(abs(pos[j] - prev[s]) if prev[s] is not None else _NEW_HEAD_COST for j, s in enumerate(perm))
            if cost < best_cost - 1e-12:  # ties (no previous head to follow): the field-side order
                best, best_cost = perm, cost
        slot_head = [-1] * n_slots
        for j, s in enumerate(best):
            slot_head[s] = j
        out.append(tuple(slot_head))
        prev = [pos[slot_head[s]] if slot_head[s] >= 0 else None for s in range(n_slots)]
    return out


_NEW_HEAD_COST = 1.0
"""m: `_head_slots`'s cost of a head put in a slot that held no head at the previous station."""


def _in_slots(f: np.ndarray, slot_head: tuple, n_zones: int) -> np.ndarray:
    """The patches f (..., P, F) of a station's heads (head j's zones at j n_zones ...) moved into
    their slots (`_head_slots`); a slot without a head takes an absent head's patches."""
    n_present = sum(h >= 0 for h in slot_head)
    absent = iter(range(n_present, len(slot_head)))  # the station's absent heads' patches (ABSENT_HEIGHT)
    order = []
    for h in slot_head:
        src = h if h >= 0 else next(absent)
        order.extend(range(src * n_zones, (src + 1) * n_zones))
    if order == list(range(f.shape[-2])):
        return f
    return f[..., order, :]


def _fill_absent(f: np.ndarray, n_zones: int) -> np.ndarray:
    """Absent patches (height `ABSENT_HEIGHT`) take the fields of their zone on the first
    present head, their height `ABSENT_DROP` below the node's highest patch (module docstring)."""
    f = f.copy()
    h = f[..., _F["height"]]
    absent = h < 0.5 * ABSENT_HEIGHT  # (phi, d, P)
    if not absent.any():
        return f
    P = f.shape[-2]
    top = np.max(np.where(absent, -np.inf, h), axis=-1)  # (phi, d)
    heads = P // n_zones
    present_head = [hd for hd in range(heads) if not absent[..., hd * n_zones].all()]
    for p in range(P):
        miss = absent[..., p]
        if not miss.any():
            continue
        z = p % n_zones
        src = f[..., present_head[0] * n_zones + z, :]
        for hd in present_head[1:]:  # a node where the first present head is absent: the next
            alt = f[..., hd * n_zones + z, :]
            src = np.where(absent[..., present_head[0] * n_zones + z, None], alt, src)
        f[..., p, :] = np.where(miss[..., None], src, f[..., p, :])
        f[..., p, _F["height"]] = np.where(miss, top - ABSENT_DROP, h[..., p])
    return f


def _onset(nodes: np.ndarray, dd: np.ndarray) -> np.ndarray:
    """The two-point onset d* (m) at each station from its phi = 0 nodes (n_x, n_d, P, F): the
    displacement nearest 0 where the highest flank patch's height less the highest running
    patch's crosses 0 (module docstring); the grid's end where it does not within the grid."""
    h = nodes[..., _F["height"]]
    flank = np.abs(nodes[..., _F["angle"]]) > FLANK_ANGLE
    g = np.where(flank, h, -np.inf).max(axis=-1) - np.where(flank, -np.inf, h).max(axis=-1)  # (n_x, n_d)
    g = np.where(np.isfinite(g), g, -1.0)  # no flank patch at a node: far from the onset
    i0 = int(np.argmin(np.abs(dd)))
    out = np.empty(g.shape[0])
    for k, gk in enumerate(g):
        if gk[i0] < 0:  # one-point at d = 0: the first crossing towards the rail (d > 0)
            up = np.nonzero(gk[i0:] >= 0)[0]
            if up.size == 0:
                out[k] = dd[-1]
                continue
            j = i0 + up[0]
        else:  # in flank contact at d = 0 already: the crossing away from the rail (d < 0)
            down = np.nonzero(gk[:i0 + 1] < 0)[0]
            if down.size == 0:
                out[k] = dd[0]
                continue
            j = down[-1] + 1
        a, b = gk[j - 1], gk[j]
        out[k] = dd[j - 1] + (dd[j] - dd[j - 1]) * (-a) / (b - a)
    return out
