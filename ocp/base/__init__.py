"""The bottom layer: the scenario file as a frozen Scenario, user errors, atomic files, progress."""
