"""Parameter sweeps: ``planning`` (grid × seeds → runs), ``pools`` (where runs execute: local
processes or Ray), ``run`` (the sweep directory, resuming, the results table and plots)."""

from testbed.sweep.planning import Plan, Run, SweepError, parse_grid, parse_seeds, plan
from testbed.sweep.pools import LocalPool, RayPool, execute
from testbed.sweep.run import MEASURED, SweepResult, default_sweep_dir, plot_metric, run_many, sweep

__all__ = ["LocalPool", "MEASURED", "Plan", "RayPool", "Run", "SweepError", "SweepResult", "default_sweep_dir",
           "execute", "parse_grid", "parse_seeds", "plan", "plot_metric", "run_many", "sweep"]
