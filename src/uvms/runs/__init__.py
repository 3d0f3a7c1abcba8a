"""One run into a directory: :mod:`~uvms.runs.run` (simulate, measure, write),
:mod:`~uvms.runs.rundir` (the directory's lock, manifest and refusal rules, used by
every verb that writes), :mod:`~uvms.runs.trajectory` (the data files and their
columns with units)."""
