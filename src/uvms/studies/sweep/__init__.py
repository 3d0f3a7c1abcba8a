"""Sweeps: many runs of one scenario, on ``dask.distributed``, into a Parquet table.

``uvms sweep SPEC.toml`` (:mod:`uvms.commands.sweep`). The sweep file's
schema and expansion are in :mod:`uvms.sweep.spec`, one run on a worker in
:mod:`uvms.sweep.execute`, the cluster and the incremental table in
:mod:`uvms.sweep.engine`, the table's columns in :mod:`uvms.sweep.table`,
the figures in :mod:`uvms.sweep.figures`. Nothing here is imported by
``import uvms``; Dask loads only when a sweep runs.
"""
