"""Sweeps: many runs of one scenario, on ``dask.distributed``, into a Parquet table.

``uvms sweep SPEC.toml`` (:mod:`uvms.cli.sweep`). The sweep file's
schema and expansion are in :mod:`uvms.studies.sweep.spec`, one run on a worker in
:mod:`uvms.studies.sweep.execute`, the cluster and the incremental table in
:mod:`uvms.studies.sweep.engine`, the table's columns in :mod:`uvms.studies.sweep.table`,
the figures in :mod:`uvms.studies.sweep.figures`. Nothing here is imported by
``import uvms``; Dask loads only when a sweep runs.
"""
