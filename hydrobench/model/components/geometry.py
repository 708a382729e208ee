"""Geometric flow areas of control edges (chapter section 2.3, Eq. 2.30-2.36, 2.41).

All areas are in m^2 for an opening ``x`` in m; a closed edge (x <= 0) has no area.
The orifice flow through any of them is Eq. 2.13, ``Q = Cd A step(dp) sqrt(2|dp|/rho)``
(:func:`hydrobench.model.orifice.turbulent_flow` with ``K = Cd A sqrt(2/rho)``).

Sharp-edged spool of diameter D, full circumference open (Eq. 2.30)::

    A = pi D x

Conical poppet of half-angle alpha on a sharp seat edge of diameter d (Eq. 2.31), and
sharp-edged poppet on a conical seat (Eq. 2.32). The flow area is the frustum spanned by
the shortest line from the sharp edge to the cone, of length ``x sin(alpha)``::

    A = pi x sin(alpha) (d - x/2 sin(2 alpha))      cone at poppet (2.31)
    A = pi x sin(alpha) (d + x/2 sin(2 alpha))      cone at seat   (2.32)
    A ~ pi d x sin(alpha)                           both, for x/2 sin(2 alpha) << d

Reading: the extraction prints a "+" in both; the sign follows from the geometry (the
foot of the perpendicular lies inside the edge circle when the cone is on the poppet,
outside when it is on the seat), checked in the tests against that construction.

Triangular grooves, n per edge (Eq. 2.33), with ``alpha`` the groove angle as the
chapter defines it (area of one groove ``tan(alpha) x^2``), and rectangular grooves of
width b (Eq. 2.34)::

    A = n tan(alpha) x^2,        A = n b x

Circular holes of diameter d uncovered by the spool edge (Eq. 2.35), the circular
segment of height x (``phi`` its central angle), and the chapter's series approximation
(Eq. 2.36; its quoted error of 5.3 % holds for x <= 0.15 d, at x = d/2 it is 20 %)::

    A / A_tot = (phi - sin(phi)) / (2 pi),   cos(phi/2) = 1 - 2x/d,   A_tot = n pi d^2/4
    A / A_tot ~ 1.7 (x/d)^1.5

The area of a conical poppet that passes from the downstream to the upstream pressure
as the poppet lifts by x (Eq. 2.41)::

    A_diff = pi d x sin(alpha) cos(alpha)
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel

SHARP_SPOOL = 0
"""Shape code: sharp-edged spool, g1 = D (Eq. 2.30)."""
POPPET_CONE = 1
"""Shape code: conical poppet on a sharp seat, g1 = d, g2 = alpha (Eq. 2.31)."""
SEAT_CONE = 2
"""Shape code: sharp poppet on a conical seat, g1 = d, g2 = alpha (Eq. 2.32)."""
TRIANGULAR = 3
"""Shape code: triangular grooves, g1 = n, g2 = alpha (Eq. 2.33)."""
RECTANGULAR = 4
"""Shape code: rectangular grooves, g1 = n, g2 = b (Eq. 2.34)."""
CIRCULAR = 5
"""Shape code: circular holes, g1 = n, g2 = d (Eq. 2.35)."""

SHAPES = {
    "sharp_spool": SHARP_SPOOL,
    "poppet_cone": POPPET_CONE,
    "seat_cone": SEAT_CONE,
    "triangular": TRIANGULAR,
    "rectangular": RECTANGULAR,
    "circular": CIRCULAR,
}
"""Shape names as written in the component files, to their codes."""


@kernel
def sharp_spool_area(x: float, diameter: float) -> float:
    """A = pi D x of a sharp-edged spool (Eq. 2.30), m^2."""
    if x <= 0.0:
        return 0.0
    return math.pi * diameter * x


@kernel
def poppet_cone_area(x: float, diameter: float, alpha: float) -> float:
    """A = pi x sin(a) (d - x/2 sin 2a) of a conical poppet on a sharp seat (Eq. 2.31)."""
    if x <= 0.0:
        return 0.0
    return math.pi * x * math.sin(alpha) * (diameter - 0.5 * x * math.sin(2.0 * alpha))


@kernel
def seat_cone_area(x: float, diameter: float, alpha: float) -> float:
    """A = pi x sin(a) (d + x/2 sin 2a) of a sharp poppet on a conical seat (Eq. 2.32)."""
    if x <= 0.0:
        return 0.0
    return math.pi * x * math.sin(alpha) * (diameter + 0.5 * x * math.sin(2.0 * alpha))


@kernel
def triangular_groove_area(x: float, grooves: float, alpha: float) -> float:
    """A = n tan(alpha) x^2 of n triangular grooves (Eq. 2.33), m^2."""
    if x <= 0.0:
        return 0.0
    return grooves * math.tan(alpha) * x * x


@kernel
def rectangular_groove_area(x: float, grooves: float, width: float) -> float:
    """A = n b x of n rectangular grooves of width b (Eq. 2.34), m^2."""
    if x <= 0.0:
        return 0.0
    return grooves * width * x


@kernel
def circular_hole_area(x: float, holes: float, diameter: float) -> float:
    """Circular-segment area of n holes of diameter d opened by x (Eq. 2.35), m^2."""
    if x <= 0.0:
        return 0.0
    if x >= diameter:
        return holes * math.pi * diameter * diameter / 4.0
    phi = 2.0 * math.acos(1.0 - 2.0 * x / diameter)
    return holes * diameter * diameter / 8.0 * (phi - math.sin(phi))


def circular_hole_area_approx(x: float, holes: float, diameter: float) -> float:
    """The chapter's series approximation A = 1.7 (x/d)^1.5 A_tot (Eq. 2.36), m^2."""
    if x <= 0.0:
        return 0.0
    return 1.7 * (x / diameter) ** 1.5 * holes * math.pi * diameter * diameter / 4.0


@kernel
def poppet_diff_area(x: float, diameter: float, alpha: float) -> float:
    """A_diff = pi d x sin(a) cos(a) (Eq. 2.41), m^2; zero while closed."""
    if x <= 0.0:
        return 0.0
    return math.pi * diameter * x * math.sin(alpha) * math.cos(alpha)


@kernel
def edge_area(shape: int, x: float, g1: float, g2: float) -> float:
    """Area of a control edge of the given shape code at opening ``x`` m (Eq. 2.30-2.35).

    ``g1``, ``g2`` are the shape's two geometric parameters (see the shape codes).
    """
    if shape == SHARP_SPOOL:
        return sharp_spool_area(x, g1)
    if shape == POPPET_CONE:
        return poppet_cone_area(x, g1, g2)
    if shape == SEAT_CONE:
        return seat_cone_area(x, g1, g2)
    if shape == TRIANGULAR:
        return triangular_groove_area(x, g1, g2)
    if shape == RECTANGULAR:
        return rectangular_groove_area(x, g1, g2)
    return circular_hole_area(x, g1, g2)
