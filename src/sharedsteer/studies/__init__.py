"""Studies: protocols as data, their expansion into trials, and the runner that executes them
serially, in a local process pool or on a Dask cluster (see ``docs/studies.md``); their results
read back (:mod:`~sharedsteer.studies.results`), reported (:mod:`~sharedsteer.studies.report`),
validated against the published ones (:mod:`~sharedsteer.studies.validate`), one trial traced
through the synthetic participant's internals (:mod:`~sharedsteer.studies.trace`) and the power of a
design (:mod:`~sharedsteer.studies.power`).

The trial function (``sharedsteer.studies.trial.run_trial``) is imported by dotted path in the
worker processes; nothing here imports it at module load.
"""

DEFAULT_TRIAL_FUNCTION = "sharedsteer.studies.trial:run_trial"
"""The trial function a study runs unless told otherwise (``MODULE:FUNCTION``); defined here, not
in :mod:`~sharedsteer.studies.runner`, so that the command line's parser reads it without
importing the runner (pandas and pyarrow, about 0.2-0.35 s)."""
