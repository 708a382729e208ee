"""Hardware-in-the-loop style testing of a controller against the emulated bench.

``spec`` reads a test file (cases, setpoints, bench variations, faults, criteria),
``verdict`` evaluates a recorded case against its criteria, ``report`` writes the
Markdown and JUnit XML reports, ``runner`` starts the graph and the controller
under test for each case.
"""
