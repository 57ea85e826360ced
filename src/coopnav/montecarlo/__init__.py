"""Monte Carlo batches: trial seeds, local and Dask backends, a resumable result store."""

from coopnav.montecarlo._backends import Backend, worker_session
from coopnav.montecarlo._dataset import load_dataset
from coopnav.montecarlo._engine import BatchProgress, BatchResult, run_batch, trial_seeds
from coopnav.montecarlo._store import TrialStore
from coopnav.montecarlo._summary import metric_by_trial, summarize_table
from coopnav.montecarlo._trial import config_sha256

__all__ = [
    "Backend",
    "BatchProgress",
    "BatchResult",
    "TrialStore",
    "config_sha256",
    "load_dataset",
    "metric_by_trial",
    "run_batch",
    "summarize_table",
    "trial_seeds",
    "worker_session",
]
