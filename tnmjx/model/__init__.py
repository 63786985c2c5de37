"""Model generation: MJCF names, the shape generator, design -> model-field arrays (SPEC 2)."""

from tnmjx.model import names
from tnmjx.model.config import ModelConfig
from tnmjx.model.fields import (
    DESIGN_FIELDS,
    ShapeIndex,
    ShapeModel,
    apply_params,
    build_shape,
    design_fields,
    design_model,
)
from tnmjx.model.generator import mjcf, nominal_design, segment_mjcf, shape_mjcf
from tnmjx.model.params import DesignParams, design_params, mu_initial_positions, net_thread_pairs

__all__ = [
    "DESIGN_FIELDS", "DesignParams", "ModelConfig", "ShapeIndex", "ShapeModel", "apply_params", "build_shape",
    "design_fields", "design_model", "design_params", "mjcf", "mu_initial_positions", "names",
    "net_thread_pairs", "nominal_design", "segment_mjcf", "shape_mjcf",
]
