"""L1 adaptive control: controllers, adaptive laws, design checks and the L1 norm."""

from .output_feedback import L1OutputFeedback
from .phi import phi, phi_inverse

__all__ = ["L1OutputFeedback", "phi", "phi_inverse"]
