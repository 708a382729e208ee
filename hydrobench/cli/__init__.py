"""The ``hydrobench`` command: one module per verb group, each parsing its arguments,
calling one library function and printing the result."""
