"""Studies over many runs: :mod:`~uvms.studies.sweep` (sweep files on Dask),
:mod:`~uvms.studies.compare` (controllers side by side), :mod:`~uvms.studies.tuning`
(the one tuning procedure for every law). Nothing here is imported by ``import uvms``."""
