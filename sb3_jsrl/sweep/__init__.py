"""Sweeps of tasks x methods x seeds on Ray (``sb3-jsrl sweep``), reported with rliable. Ray, rliable, pandas and
matplotlib (the ``sweep`` extra) are imported only when a sweep runs or a report is made; pyarrow (which Ray brings)
opens the storage."""

from typing import TYPE_CHECKING

from sb3_jsrl.common.lazy import lazy_attributes

if TYPE_CHECKING:
    from sb3_jsrl.sweep.runner import SweepSummary, run_sweep
    from sb3_jsrl.sweep.spec import SweepSpec, load_spec, spec_from_dict
    from sb3_jsrl.sweep.storage import Storage, open_storage, read_result, trial_dir, trial_key
    from sb3_jsrl.sweep.trial import execute_trial, trial_command

# Imported when first used: `sb3-jsrl --help` imports sb3_jsrl.sweep.cli, and with it this package, without torch.
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        **dict.fromkeys(["SweepSummary", "run_sweep"], "sb3_jsrl.sweep.runner"),
        **dict.fromkeys(["SweepSpec", "load_spec", "spec_from_dict"], "sb3_jsrl.sweep.spec"),
        **dict.fromkeys(["Storage", "open_storage", "read_result", "trial_dir", "trial_key"], "sb3_jsrl.sweep.storage"),
        **dict.fromkeys(["execute_trial", "trial_command"], "sb3_jsrl.sweep.trial"),
    },
)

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
