"""ltlrl.experiments: experiments, sweeps and the library side of the CLI.

``ltlrl.experiments.sweep(fn, configs, *, executor=None, progress=True)`` runs independent
jobs on a local process pool or a Dask cluster (see :mod:`ltlrl.experiments.sweep`).
"""

from ltlrl.experiments import sweep as sweep  # a callable module: sweep(fn, configs)

__all__ = ["sweep"]
