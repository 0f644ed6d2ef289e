"""SymPy derivation of the headscan manipulator model and the code generated from it.

The derivation modules (``parameters``, ``geometry``, ``kinematics``, ``statics``, ``dynamics``,
``codegen``) import SymPy and run only in ``headscan derive``. At run time the toolkit uses
``symbolic.functions``, which builds CasADi Functions from the committed, generated
``symbolic/generated/model.py`` and never imports SymPy.
"""
