"""The headscan run time: the scenario, the model, the task, the methods, analysis, outputs,
studies and the command line, in layers from the bottom (README, "How the pieces fit")."""
