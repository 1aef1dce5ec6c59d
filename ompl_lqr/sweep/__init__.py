"""Monte-Carlo sweeps and distributed runs (docs/sweeps.md): a spec (:mod:`.spec`) names a base
scenario or scene and the factors to vary (:mod:`.factors`); the design (:mod:`.design`) expands
it into seeded runs; workers (:mod:`.workers`) keep robots and controllers warm and run each run
in a fork (:mod:`.isolation`); executors (:mod:`.executors`) spread runs over Ray actors or run
them in this process; every finished run is a row of a Parquet table (:mod:`.results`, columns in
:mod:`.metrics`); :mod:`.report` writes report.md with the figures (numbers in :mod:`.analysis`).
"""
from .design import Design, Run, run_seed
from .results import read_results
from .runner import SweepOutcome, plan, run_sweep
from .spec import SweepSpec

__all__ = ["Design", "Run", "SweepOutcome", "SweepSpec", "plan", "read_results", "run_seed", "run_sweep"]
