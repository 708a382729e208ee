"""Simulation layer: the plant (model + solver stepped tick by tick), the offline run,
faults and measured inputs. It turns SI configuration into recordings; it reads no
YAML itself and imports no ROS."""
