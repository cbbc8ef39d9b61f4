"""hexaplan application layer: translates between the world and planning.

Importing it (the CLI, the REST server, the job worker, ``hexaplan bench`` and its workers)
sets the BLAS libraries to one thread per process when the environment sets none of
:data:`BLAS_THREAD_VARIABLES` (if it sets any, it is left as it is): hexaplan runs plans in
parallel *processes* (``bench --workers``, several REST workers), and the 6-DOF contact
optimisation's SLSQP calls LAPACK, whose spinning threads then fight over the cores
(sixdof_dock, two plans at once on the 2-core machine: 1.84 s a plan with OpenBLAS's default
threads, 0.74 s with one; one plan alone 0.75 s either way). It also makes results
independent of the machine's core count (BLAS splits its work by thread). It must run before
numpy is imported, hence here: scripts that import numpy first (the ``benchmarks/*.py``
scripts) keep the library's default unless run with ``OPENBLAS_NUM_THREADS=1``.
"""

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that set the BLAS libraries' thread counts."""

if not any(name in os.environ for name in BLAS_THREAD_VARIABLES):
    for _name in BLAS_THREAD_VARIABLES:
        os.environ[_name] = "1"
