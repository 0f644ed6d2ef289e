"""Task geometry, trajectory planning and the d2 optimisation of the headscan manipulator."""
