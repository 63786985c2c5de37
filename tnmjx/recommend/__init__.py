"""GNN-NavCo (SPEC section 8): subgraph data sets, the edge-flow network, its training and the recommender.

* :mod:`~tnmjx.recommend.dataset` -- :func:`build_dataset` (resumable, ``.npz`` + JSON) and the Design adapter;
* :mod:`~tnmjx.recommend.model` -- :class:`EdgeFlowNet`, exactly antisymmetric edge flows;
* :mod:`~tnmjx.recommend.train` -- edge + cycle losses, sign accuracy, :func:`train`;
* :mod:`~tnmjx.recommend.checkpoint` -- :class:`TrainedModel`, weights-only checkpoints;
* :mod:`~tnmjx.recommend.recommender` -- least-squares scores and :class:`GNNRecommender` for MDPSO;
* :mod:`~tnmjx.recommend.synthetic` -- a synthetic objective with a known best combination per context.
"""

from tnmjx.recommend.checkpoint import TrainedModel, load_model, save_model
from tnmjx.recommend.dataset import SubgraphDataset, build_dataset, design_objective, load_dataset, save_dataset
from tnmjx.recommend.model import EdgeFlowNet, ModelConfig
from tnmjx.recommend.recommender import (
    TETHERNET_GROUPS,
    GNNRecommender,
    least_squares_scores,
    neighbourhood,
    node_scorer,
    sample_subgraphs,
    tethernet_recommender,
)
from tnmjx.recommend.synthetic import SyntheticObjective, synthetic_objective
from tnmjx.recommend.train import (
    TrainConfig,
    TrainResult,
    cycle_loss,
    cycle_ratio,
    edge_loss,
    evaluate_model,
    initial_model,
    sign_accuracy,
    train,
)

__all__ = [
    "TETHERNET_GROUPS", "EdgeFlowNet", "GNNRecommender", "ModelConfig", "SubgraphDataset", "SyntheticObjective",
    "TrainConfig", "TrainResult", "TrainedModel", "build_dataset", "cycle_loss", "cycle_ratio", "design_objective",
    "edge_loss", "evaluate_model", "initial_model", "least_squares_scores", "load_dataset", "load_model",
    "neighbourhood", "node_scorer", "sample_subgraphs", "save_dataset", "save_model", "sign_accuracy",
    "synthetic_objective", "tethernet_recommender", "train",
]
