"""Evaluation: objective, SQLite store, evaluator, Dask backend, sweeps (SPEC sections 5 and 7)."""

from tnmjx.evaluate.csvio import RowError, read_designs, write_designs
from tnmjx.evaluate.evaluator import (
    Batch,
    CaptureEvaluator,
    EvaluateConfig,
    Results,
    ShapeModelCache,
    design_steps,
    evaluate,
    mission_bytes,
    plan_batches,
)
from tnmjx.evaluate.keys import key_of, model_version
from tnmjx.evaluate.objective import (
    BETA_DEFAULT,
    BETA_FACTOR,
    ObjectiveConfig,
    beta_from_fuel,
    beta_from_store,
    objective,
    violation,
)
from tnmjx.evaluate.sample import SAMPLERS, sample
from tnmjx.evaluate.store import OUTCOME_COLUMNS, OUTCOME_NAMES, Store

__all__ = [
    "BETA_DEFAULT", "BETA_FACTOR", "OUTCOME_COLUMNS", "OUTCOME_NAMES", "SAMPLERS", "Batch", "CaptureEvaluator",
    "EvaluateConfig", "ObjectiveConfig", "Results", "RowError", "ShapeModelCache", "Store", "beta_from_fuel",
    "beta_from_store", "design_steps", "evaluate", "key_of", "mission_bytes", "model_version", "objective",
    "plan_batches", "read_designs", "sample", "violation", "write_designs",
]
