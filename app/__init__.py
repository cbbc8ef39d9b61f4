"""hexaplan application layer: translates between the world and planning.

Importing it (the CLI, the REST server, the job worker, ``hexaplan bench``'s workers) sets
the BLAS thread count to one per process unless the environment already says otherwise:
hexaplan runs plans in parallel *processes* (``bench --workers``, several REST workers), and
the 6-DOF contact optimisation's SLSQP calls LAPACK, whose spinning threads then fight over
the cores (sixdof_dock, two plans at once on the 2-core machine: 1.84 s a plan with
OpenBLAS's default threads, 0.74 s with one; one plan alone 0.75 s either way). One thread
also gives the same floating-point results whatever the machine's core count. It must run
before numpy is imported, hence here.
"""

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that set the BLAS libraries' thread counts."""

for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")
