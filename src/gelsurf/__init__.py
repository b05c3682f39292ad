"""gelsurf: polymer gels with swelling material surfaces (coupled large-deformation
elasticity and solvent transport in a body and in a membrane on its boundary)."""

__version__ = "0.1.0"

import os as _os

# One BLAS thread: the sparse direct solves are small and NGSolve threads the assembly;
# a multi-threaded OpenBLAS on a busy 2-core machine made factorisations ~10x slower
# (measured).  A user's own setting wins.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
