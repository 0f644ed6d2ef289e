"""The whole-trajectory optimal control of d2: the problem stated once, its initial guess, two
transcriptions and IPOPT; ``solve`` is the method."""

from ocp.methods.optimal.branches import solve

__all__ = ["solve"]
