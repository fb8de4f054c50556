"""L1 adaptive control: controllers, adaptive laws, design checks and the L1 norm."""

from .baselines import (
    MRACController,
    NominalController,
    nominal_output_feedback,
    nominal_state_feedback,
)
from .design import (
    BandwidthSearch,
    InputConditionCheck,
    L1StabilityCheck,
    check_input_condition,
    first_order_filter,
    l1_stability_lambda,
    min_filter_bandwidth,
)
from .norm import L1NormDetails, l1_norm, l1_norm_details
from .output_feedback import L1OutputFeedback
from .phi import phi, phi_inverse
from .projection import ProjectionBound, ProjectionLaw
from .state_feedback import (
    FilterCheck,
    L1ProjectionStateFeedback,
    L1StateFeedback,
    check_filter_requirements,
    transmission_zeros,
    unmatched_basis,
)

__all__ = [
    "BandwidthSearch",
    "InputConditionCheck",
    "L1StabilityCheck",
    "L1NormDetails",
    "L1OutputFeedback",
    "MRACController",
    "NominalController",
    "ProjectionBound",
    "ProjectionLaw",
    "check_input_condition",
    "first_order_filter",
    "l1_norm",
    "l1_norm_details",
    "l1_stability_lambda",
    "min_filter_bandwidth",
    "nominal_output_feedback",
    "nominal_state_feedback",
    "phi",
    "phi_inverse",
    "FilterCheck",
    "L1ProjectionStateFeedback",
    "L1StateFeedback",
    "check_filter_requirements",
    "transmission_zeros",
    "unmatched_basis",
]
