"""SymPy derivation of the headscan manipulator model and the code generated from it.

The derivation modules (``parameters``, ``geometry``, ``kinematics``, ``statics``,
``dynamics``, ``constraints``, ``codegen``) import SymPy and run only in ``headscan derive``,
which writes ``symbolic/generated/``. The run time (``ocp/``) imports ``symbolic.generated``
only, and never SymPy.
"""
