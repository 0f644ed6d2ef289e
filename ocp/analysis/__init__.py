"""Analysis of solutions: the report's validation (eq. 28), certificates, per-penetration points."""
