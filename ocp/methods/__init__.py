"""The redundancy-resolution methods, one signature solve(traj, scenario, quiet) -> Solution."""
