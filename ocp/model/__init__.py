"""The model at run time: CasADi functions and C from symbolic/generated, poses over d2, IIK."""
