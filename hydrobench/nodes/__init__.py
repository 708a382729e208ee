"""ROS 2 nodes of the bench: plant, signal, controller and recorder, thin over the core.

Each node is a module with a ``main()`` (the console scripts of the same names) and runs
as its own process; ``hydrobench run`` (hydrobench.nodes.graph) starts and stops them together.
The topic contract they speak is in docs/interface.md and hydrobench.io.topics.
"""

NODES = ('plant', 'signal', 'controller', 'recorder')
"""The node executables, by module name under hydrobench.nodes."""
