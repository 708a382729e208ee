"""Parameter specs of the components: names, kinds, datasheet units, checks (plain data).

A component declares the keys of its parameter section as :class:`Param` entries beside
its kernels (``relief_spool.SPEC``, ``counterbalance.SPEC``, ...). The config layer
(:mod:`hydrobench.config.components`) reads the YAML files against these specs and
converts the datasheet units to SI; the components and circuits only see SI values.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """One parameter: its kind, the datasheet unit of plain numbers, bounds, a description.

    ``kind`` is a quantity kind of the config layer's units (``pressure``, ``length``,
    ``stiffness``, ...), ``"choice"`` (with ``choices``), ``"table"`` (a list of [a, b]
    pairs of the kinds in ``columns``), ``"list"`` (a list of quantities of the kind
    ``columns[0]`` in the datasheet unit ``unit``) or ``"edge"`` (a control edge's
    geometry, see :data:`EDGE_KEYS`). An ``optional`` parameter may be left out and is
    then None. Bounds (``positive``, ``min``, ``max``) are in SI.
    """

    kind: str
    unit: str | None = None
    doc: str = ""
    positive: bool = False
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    columns: tuple[str, str] = ("", "")
    optional: bool = False


Spec = dict[str, Param]
"""The keys of one parameter section."""

EDGE_KEYS: dict[str, dict[str, tuple[str, str]]] = {
    "sharp_spool": {"diameter": ("length", "mm")},
    "poppet_cone": {"diameter": ("length", "mm"), "angle": ("angle", "deg")},
    "seat_cone": {"diameter": ("length", "mm"), "angle": ("angle", "deg")},
    "triangular": {"grooves": ("number", ""), "angle": ("angle", "deg")},
    "rectangular": {"grooves": ("number", ""), "width": ("length", "mm")},
    "circular": {"holes": ("number", ""), "diameter": ("length", "mm")},
}
"""The geometric keys of each edge shape (chapter Eq. 2.30-2.35), in the order (g1, g2)."""

EDGE_COMMON: dict[str, tuple[str, str]] = {
    "overlap": ("length", "mm"), "discharge_coefficient": ("number", ""),
    "leakage": ("orifice", "l/(min*bar^0.5)")}
"""The keys every edge may have besides its geometry: (kind, datasheet unit)."""


def valve_keys(setting_doc: str) -> Spec:
    """The keys every pressure or flow valve's section has: edge, spring and setting, travel,
    oil and smoothing (its damping keys are ``damping.SPEC``)."""
    return {
        "discharge_coefficient": Param("number", positive=True),
        "spring_rate": Param("stiffness", "N/mm", positive=True),
        "setting": Param("pressure", "bar", setting_doc, positive=True),
        "max_opening": Param("length", "mm", positive=True),
        "density": Param("density", "kg/m^3", positive=True),
        "smoothing": SMOOTHING,
    }


PRESSURE = Param("pressure", "bar", positive=True)
GAUGE_PRESSURE = Param("pressure", "bar", min=0.0)
BULK_MODULUS = Param("pressure", "GPa", positive=True)
SMOOTHING = Param("pressure", "Pa", "dp0 of Eq. 2.14", positive=True)
VOLUME = Param("volume", "l", positive=True)
LENGTH = Param("length", "mm", positive=True)
DENSITY = Param("density", "kg/m^3", positive=True)
COEFFICIENT = Param("number", positive=True)
FLOW = Param("flow", "l/min", positive=True)
FLOW_OR_ZERO = Param("flow", "l/min", min=0.0)
ORIFICE = Param("orifice", "l/(min*bar^0.5)", positive=True)
ORIFICE_OR_ZERO = Param("orifice", "l/(min*bar^0.5)", min=0.0)
DURATION = Param("time", "s", positive=True)
DURATION_MS = Param("time", "ms", positive=True)
INSTANT_MS = Param("time", "ms", min=0.0)
"""The parameters many sections share, in their datasheet units."""
