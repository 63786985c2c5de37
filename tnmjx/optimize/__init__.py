"""Optimizers (SPEC section 9): MDPSO, problem encodings, SQP refinement, checkpoints.

* :mod:`~tnmjx.optimize.space` -- mixed variables (Real, Integer, Discrete, Choice) and the Space;
* :mod:`~tnmjx.optimize.mdpso` -- MDPSO as ``init / ask / tell`` over an immutable state;
* :mod:`~tnmjx.optimize.driver` -- :func:`minimize` and :func:`resume`;
* :mod:`~tnmjx.optimize.checkpoint` -- atomic ``.npz`` + JSON checkpoints;
* :mod:`~tnmjx.optimize.problems` -- the problem interface and analytic test problems (psig20 included);
* :mod:`~tnmjx.optimize.encodings` -- the tether-net encodings, evaluator and recommender interfaces;
* :mod:`~tnmjx.optimize.sqp` -- SLSQP refinement with batched finite differences and the noise
  scan that picks their step.
"""

from tnmjx.optimize.checkpoint import checkpoint_beside, load_checkpoint, save_checkpoint
from tnmjx.optimize.driver import Result, default_params, evaluation_rng, minimize, resume
from tnmjx.optimize.encodings import (
    AnalyticEvaluator,
    Evaluator,
    IntegerEncoding,
    KeepRecommender,
    RandomNeighbourRecommender,
    Recommender,
    RecommenderEncoding,
    SubgraphRecommender,
    tethernet_integer_encoding,
    tethernet_recommender_encoding,
    tethernet_space,
)
from tnmjx.optimize.mdpso import (
    MDPSO,
    Collapsed,
    IterationRecord,
    MDPSOParams,
    MDPSOState,
    collapsed,
    diversity,
    initial_population,
)
from tnmjx.optimize.problems import (
    AnalyticProblem,
    Evaluation,
    Problem,
    constrained_sphere,
    load_psig20,
    mixed_rosenbrock,
    mixed_sphere,
    psig20_optimum,
    psig20_problem,
)
from tnmjx.optimize.space import Choice, Discrete, Integer, Real, Space
from tnmjx.optimize.sqp import (
    SCAN_STEPS,
    DesignRefineResult,
    NoiseScan,
    RefineResult,
    noise_scan,
    refine,
    refine_design,
    scan_design,
)

__all__ = [
    "AnalyticEvaluator", "AnalyticProblem", "Choice", "Collapsed", "DesignRefineResult", "Discrete",
    "Evaluation", "Evaluator", "Integer", "IntegerEncoding", "IterationRecord", "KeepRecommender", "MDPSO",
    "MDPSOParams", "MDPSOState", "NoiseScan", "Problem", "RandomNeighbourRecommender", "Real", "Recommender",
    "RecommenderEncoding", "RefineResult", "Result", "SCAN_STEPS", "Space", "SubgraphRecommender",
    "checkpoint_beside", "collapsed", "constrained_sphere", "default_params", "diversity", "evaluation_rng",
    "initial_population", "load_checkpoint", "load_psig20", "minimize", "mixed_rosenbrock", "mixed_sphere",
    "noise_scan", "psig20_optimum", "psig20_problem", "refine", "refine_design", "resume", "save_checkpoint",
    "scan_design", "tethernet_integer_encoding", "tethernet_recommender_encoding", "tethernet_space",
]
