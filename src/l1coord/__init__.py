"""l1coord: L1 adaptive control and distributed multi-agent coordination.

Implements the system of *Adaptive Control for Distributed Multi-Agent
Coordination* (J. Luo, 2013): L1 adaptive output feedback for non-affine MIMO
nonlinear plants (chapter 2), the L1 toolbox around it, and the coordination
framework built on it.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
