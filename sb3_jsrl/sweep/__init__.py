"""Sweeps of tasks x methods x seeds on Ray (``sb3-jsrl sweep``), reported with rliable. Ray, rliable, pandas and
matplotlib (the ``sweep`` extra) are imported only when a sweep runs or a report is made; pyarrow (which Ray brings)
opens the storage."""

from sb3_jsrl.sweep.runner import SweepSummary, run_sweep
from sb3_jsrl.sweep.spec import SweepSpec, load_spec, spec_from_dict
from sb3_jsrl.sweep.storage import Storage, open_storage, read_result, trial_dir, trial_key
from sb3_jsrl.sweep.trial import execute_trial, trial_command

__all__ = [
    "Storage",
    "SweepSpec",
    "SweepSummary",
    "execute_trial",
    "load_spec",
    "open_storage",
    "read_result",
    "run_sweep",
    "spec_from_dict",
    "trial_command",
    "trial_dir",
    "trial_key",
]
