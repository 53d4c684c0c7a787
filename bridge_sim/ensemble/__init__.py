"""Ensembles of FD runs: parameter grids, chunks, local and Dask execution, outputs.

- ``grid``: the sweep's plan (winds x initial amplitudes x bridge variants), parsed and
  validated before any work starts;
- ``members``: one chunk of members run with the batched kernel
  (``bridge_sim.physics.fd.batch``) until each settles (the criterion is stated there);
- ``execute``: chunks run locally (threads: the kernel releases the GIL) or on a Dask
  ``distributed`` cluster, cached per chunk so that a rerun does only what is missing;
- ``outputs``: the members table, the brute-force separatrix and the basin-map PNG.

Dask is imported only by ``execute`` and only when a scheduler is asked for; the physics
never imports it.
"""
