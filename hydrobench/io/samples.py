"""Which bench measurement goes to which topic, for bags and for the plant node.

One table so that ``hydrobench simulate`` and the node graph record the same
topics, types and units.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hydrobench.io import topics as T

if TYPE_CHECKING:
    from hydrobench.io.bag import BagWriter
    from hydrobench.simulation.plant import Sample

JOINT_NAMES = {'cylinder': 'piston', 'motor': 'shaft'}

PRESSURE_FIELDS = (
    (T.PRESSURE_A.name, 'p_a'),
    (T.PRESSURE_B.name, 'p_b'),
    (T.PRESSURE_SUPPLY.name, 'p_supply'),
    (T.PRESSURE_TANK.name, 'p_tank'),
)
"""FluidPressure topics and the Sample field each carries (absolute Pa)."""

FLOAT_FIELDS = (
    (T.VALVE_SPOOL.name, 'spool'),
    (T.FLOW_A.name, 'q_a'),
    (T.FLOW_B.name, 'q_b'),
    (T.FLOW_SUPPLY.name, 'q_supply'),
    (T.FLOW_TANK.name, 'q_tank'),
)
"""Float64 topics the plant publishes and the Sample field of each (V, m^3/s)."""


def joint_topic(actuator: str) -> str:
    """The JointState topic of ``actuator`` ('cylinder' or 'motor')."""
    return T.CYLINDER_JOINT_STATE.name if actuator == 'cylinder' else T.MOTOR_JOINT_STATE.name


def write_sample(
    writer: BagWriter, t_ns: int, sample: Sample, actuator: str, setpoint: float | None = None
) -> None:
    """Write one plant sample (and the command and setpoint) to the bag at ``t_ns``."""
    writer.write_float64(T.VALVE_COMMAND.name, t_ns, sample.command)
    for topic, field in FLOAT_FIELDS:
        writer.write_float64(topic, t_ns, getattr(sample, field))
    for topic, field in PRESSURE_FIELDS:
        writer.write_fluid_pressure(topic, t_ns, getattr(sample, field))
    writer.write_joint_state(
        joint_topic(actuator),
        t_ns,
        [JOINT_NAMES[actuator]],
        [sample.position],
        [sample.velocity],
        [sample.effort],
    )
    if setpoint is not None:
        writer.write_float64(T.SETPOINT.name, t_ns, setpoint)
