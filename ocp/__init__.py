"""The headscan run time: the scenario, the model, the task, the methods, analysis, outputs,
studies and the command line, in layers from the bottom (README, "How the pieces fit")."""

import os

# One BLAS thread unless the user asks for more: the NLP's matrices are small and banded, so
# OpenBLAS's extra threads (CasADi bundles it for MUMPS) only spin, which measured 0.1 s of
# system time in a 0.3 s solve and takes the other core from a parallel sweep's worker. Set
# before CasADi or NumPy load their BLAS, which read these once.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
