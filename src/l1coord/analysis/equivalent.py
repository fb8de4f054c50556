"""The fixed linear controller that chapter-2 L1 tends to as ``T_s -> 0``.

With ``T_s -> 0`` the piecewise-constant law (2.3.2) makes ``sigma_hat`` the
signal ``sigma = y' - A_m y - B_m u`` itself, and the control (2.3.3)-(2.3.4)
``u = B_m^-1 (k_g r - C(s) sigma)`` with ``C(s) = -(sI - kW)^-1 kW`` becomes

.. math::

    u = B_m^{-1} (I - C)^{-1} \\big(k_g r - C (sI - A_m)\\, y\\big)
      = B_m^{-1} \\big[k_g r + kW y - \\tfrac{kW}{s} (k_g r + A_m y)\\big],

which for ``W = -I`` (``C = k / (s + k)``) is
``u = B_m^-1 [k_g r + (k/s) k_g r - k y + (k A_m / s) y]``: a PI controller on
``y`` with feed-forward, no adaptation left.  This is the observation of
P. A. Ioannou, A. M. Annaswamy, K. S. Narendra et al., "L1-adaptive control:
stability, robustness, and interpretations", IEEE TAC 59(11), 2014.  In state
space, with one integrator per channel,

.. math::  z' = k_g r + A_m y, \\quad u = B_m^{-1} (k_g r + kW y - kW z), \\quad z(0) = y(0),

where ``z(0) = y(0)`` makes the two controllers start alike (the filter at
rest, ``yhat(0) = y(0)``).  :class:`EquivalentLinearController` runs it in the
compiled engine; :func:`controller_state_space` gives its linear model from
``y`` to ``u`` for the margins of :mod:`l1coord.analysis.margins`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_square, check_hurwitz, check_nonsingular, positive, steps_per
from ..errors import ParameterTypeError, ValidationError, describe
from ..filters import chapter2_filter
from ..lti import StateSpace
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants

__all__ = ["EquivalentLinearController", "LAYOUT", "equivalent_linear", "controller_state_space"]


#: Parameters and state of the controller.
LAYOUT = Layout(
    name="equivalent linear controller",
    sizes=("m", "nr"),
    params=(
        ("ham", ("m", "m")),  # h A_m
        ("g", ("m", "nr")),  # G
        ("hg", ("m", "nr")),  # h G
        ("bi", ("m", "m")),  # B_m^-1
        ("kw", ("m", "m")),  # k W
    ),
    state=(("z", "m", "output"), ("work", "m")),
)


def eq_init(t, y, ref, pc, cs):
    """``z(0) = y(0)``."""
    m, s_z = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(m):
        cs[s_z + i] = y[i]


def eq_sample(t, y, ref, pc, cs):
    """No adaptation."""
    return


def eq_control(t, y, ref, pc, cs, u):
    """``u = B_m^-1 (G ref + kW (y - z))``."""
    m, nr, o_g, o_bi, o_kw, s_z, s_work = layout_constants()
    for i in range(m):
        s = 0.0
        for j in range(nr):
            s += pc[o_g + i * nr + j] * ref[j]
        for j in range(m):
            s += pc[o_kw + i * m + j] * (y[j] - cs[s_z + j])
        cs[s_work + i] = s
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += pc[o_bi + i * m + j] * cs[s_work + j]
        u[i] = s


def eq_advance(t, y, ref, u, pc, cs):
    """``z += h (G ref + A_m y)``: exact over the step with ``y`` and ``ref`` held."""
    m, nr, o_ham, o_hg, s_z = layout_constants()
    for i in range(m):
        s = 0.0
        for j in range(nr):
            s += pc[o_hg + i * nr + j] * ref[j]
        for j in range(m):
            s += pc[o_ham + i * m + j] * y[j]
        cs[s_z + i] += s


@dataclass(frozen=True, eq=False)
class EquivalentLinearController(LayoutController):
    """The linear controller ``z' = G ref + A_m y``, ``u = B_m^-1 (G ref + kW (y - z))``.

    Parameters
    ----------
    A_m, B_m, W : (m, m) array_like
        As in :class:`l1coord.l1.L1OutputFeedback`.
    k : float
        Filter gain.
    G : (m, n_ref) array_like
        Feed-forward matrix with ``k_g r = G ref`` (``k_g`` itself for a reference
        ``r``).
    T_s : float
        Period of the (empty) sample kernel; the default integration step.
    """

    A_m: np.ndarray
    B_m: np.ndarray
    W: np.ndarray
    k: float
    G: np.ndarray
    T_s: float = 1e-4

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        m = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        B_m = as_square("B_m", self.B_m, m)
        check_nonsingular("B_m", B_m)
        W = as_square("W", self.W, m)
        G = np.atleast_2d(np.asarray(self.G, dtype=float))
        if G.ndim != 2 or G.shape[0] != m:
            raise ValidationError(describe("G", f"a matrix with {m} rows", G.shape))
        for key, val in (
            ("A_m", A_m),
            ("B_m", B_m),
            ("W", W),
            ("k", positive("k", self.k)),
            ("G", G),
            ("T_s", positive("T_s", self.T_s)),
        ):
            object.__setattr__(self, key, val)

    @property
    def n_outputs(self) -> int:
        return self.A_m.shape[0]

    n_inputs = n_outputs

    @property
    def n_ref(self) -> int:
        return self.G.shape[1]

    def layout(self) -> BoundLayout:
        """The parameter and state layout of this design (:data:`LAYOUT`, bound to its sizes)."""
        return LAYOUT.bind(dict(m=self.n_outputs, nr=self.n_ref))

    def kernels(self) -> dict[str, Kernel]:
        return self.layout().kernels(eq_init, eq_sample, eq_control, eq_advance)

    def sample_steps(self, h: float) -> int:
        return steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        self.sample_steps(h)
        return self.layout().pack(
            dict(
                ham=h * self.A_m,
                g=self.G,
                hg=h * self.G,
                bi=np.linalg.inv(self.B_m),
                kw=self.k * self.W,
            )
        )

    def state_space(self) -> StateSpace:
        """Linear model from ``y`` to ``u`` (reference off): states ``z``."""
        Bi = np.linalg.inv(self.B_m)
        kW = self.k * self.W
        return StateSpace(np.zeros((self.n_outputs,) * 2), self.A_m, -Bi @ kW, Bi @ kW)


def equivalent_linear(controller, *, T_s: float | None = None) -> EquivalentLinearController:
    """The ``T_s -> 0`` limit of an :class:`l1coord.l1.L1OutputFeedback` design.

    Requires the chapter-2 filter ``C(s) = -(sI - kW)^-1 kW`` (a custom
    ``filter`` has no closed form here and is refused).  ``T_s`` (the default
    integration step of the result) is the L1 design's by default.
    """
    from ..l1 import L1OutputFeedback

    if not isinstance(controller, L1OutputFeedback):
        raise ParameterTypeError(
            describe("controller", "an l1coord.l1.L1OutputFeedback", type(controller).__name__)
        )
    ref = chapter2_filter(controller.k, controller.W).system
    fs = controller.filter.system
    same = all(
        a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=0.0)
        for a, b in ((fs.A, ref.A), (fs.B, ref.B), (fs.C, ref.C), (fs.D, ref.D))
    )
    if not same:
        raise ValidationError(
            describe(
                "controller.filter",
                "the chapter-2 filter C(s) = -(sI - kW)^-1 kW (no closed form for others)",
                "a custom filter",
            )
        )
    return EquivalentLinearController(
        A_m=controller.A_m,
        B_m=controller.B_m,
        W=controller.W,
        k=controller.k,
        G=controller.feedforward_matrix(),
        T_s=controller.T_s if T_s is None else T_s,
    )


def controller_state_space(controller) -> StateSpace:
    """Linear model from the measured output to the control, the reference off.

    Accepts a :class:`l1coord.l1.baselines.NominalController` (the static gain
    ``K_x``), an :class:`EquivalentLinearController`, an
    :class:`l1coord.l1.L1OutputFeedback` (its ``T_s -> 0`` limit,
    :func:`equivalent_linear`) or a :class:`l1coord.lti.StateSpace` (returned).
    """
    from ..l1 import L1OutputFeedback
    from ..l1.baselines import NominalController

    if isinstance(controller, StateSpace):
        return controller
    if isinstance(controller, NominalController):
        return StateSpace(np.zeros((0, 0)), None, None, controller.K_x)
    if isinstance(controller, L1OutputFeedback):
        controller = equivalent_linear(controller)
    if isinstance(controller, EquivalentLinearController):
        return controller.state_space()
    raise ParameterTypeError(
        describe(
            "controller",
            "a NominalController, L1OutputFeedback, EquivalentLinearController or StateSpace",
            type(controller).__name__,
        )
    )
