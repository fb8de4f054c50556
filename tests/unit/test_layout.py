"""The declarative controller layout: packing, offsets as constants, recorded state."""

import numpy as np
import pytest

from l1coord.errors import CompilationError, ParameterTypeError, ShapeError
from l1coord.sim.layout import Layout, layout_constants

DEMO = Layout(
    name="demo",
    sizes=("m", "nf"),
    params=(("gain", ()), ("a", ("m", "m")), ("b", ("nf", "m")), ("v", "m")),
    state=(("x", "m", "output"), ("eta", "nf", "filter_state"), ("work", "max(2 * m, nf)")),
)


def demo_control(t, y, ref, pc, cs, u):
    m, o_gain, o_a, s_x = layout_constants()
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += pc[o_a + i * m + j] * y[j]
        cs[s_x + i] = s
        u[i] = pc[o_gain] * s


def demo_unknown(t, y, ref, pc, cs, u):
    m, o_missing = layout_constants()
    u[0] = pc[o_missing] * m


def test_offsets_follow_the_declared_order_and_shapes():
    lay = DEMO.bind({"m": 2, "nf": 3})
    c = lay.constants
    # offsets are cumulative sums of the block sizes, in declaration order
    assert (c["o_gain"], c["o_a"], c["o_b"], c["o_v"]) == (0, 1, 1 + 4, 1 + 4 + 6)
    assert lay.n_params == 1 + 4 + 6 + 2
    assert (c["s_x"], c["s_eta"], c["s_work"]) == (0, 2, 5)
    assert lay.n_state == 2 + 3 + max(4, 3)
    assert (c["m"], c["nf"]) == (2, 3)
    # scratch is not recorded
    assert lay.state_layout() == {"x": (0, 2, "output"), "eta": (2, 5, "filter_state")}


def test_pack_places_each_block_where_its_offset_says():
    lay = DEMO.bind({"m": 2, "nf": 3})
    a = np.arange(4.0).reshape(2, 2)
    b = 10 + np.arange(6.0).reshape(3, 2)
    pc = lay.pack(dict(gain=7.0, a=a, b=b, v=[-1.0, -2.0]))
    assert pc.dtype == np.float64 and pc.shape == (lay.n_params,)
    assert pc[lay.constants["o_gain"]] == 7.0
    np.testing.assert_array_equal(pc[lay.param_slice("a")].reshape(2, 2), a)
    np.testing.assert_array_equal(pc[lay.param_slice("b")].reshape(3, 2), b)
    np.testing.assert_array_equal(pc[lay.param_slice("v")], [-1.0, -2.0])


def test_pack_refuses_wrong_shapes_and_missing_or_unknown_blocks():
    lay = DEMO.bind({"m": 2, "nf": 3})
    good = {"gain": 1.0, "a": np.eye(2), "b": np.zeros((3, 2)), "v": np.zeros(2)}
    with pytest.raises(ShapeError, match=r"demo parameter 'b'.*\(3, 2\).*\(2, 3\)"):
        lay.pack({**good, "b": np.zeros((2, 3))})
    with pytest.raises(ShapeError, match="'gain'"):
        lay.pack({**good, "gain": [1.0]})
    with pytest.raises(ParameterTypeError, match="missing \\['v'\\]"):
        lay.pack({k: v for k, v in good.items() if k != "v"})
    with pytest.raises(ParameterTypeError, match="unknown \\['w'\\]"):
        lay.pack({**good, "w": 1.0})


def test_bind_refuses_missing_and_non_integer_sizes():
    with pytest.raises(ParameterTypeError, match="sizes of the demo layout"):
        DEMO.bind({"m": 2})
    with pytest.raises(ParameterTypeError, match="size 'nf'"):
        DEMO.bind({"m": 2, "nf": 3.0})


def test_duplicate_block_names_are_refused():
    with pytest.raises(ParameterTypeError, match="unique"):
        Layout(name="dup", sizes=("m",), params=(("a", "m"), ("a", "m")), state=())


def test_specialised_kernel_reads_its_offsets_as_constants():
    lay = DEMO.bind({"m": 2, "nf": 1})
    pc = lay.pack(dict(gain=3.0, a=[[1.0, 2.0], [3.0, 4.0]], b=np.zeros((1, 2)), v=np.zeros(2)))
    cs, u = np.zeros(lay.n_state), np.zeros(2)
    control = lay.specialised(demo_control)
    control(0.0, np.array([1.0, -1.0]), np.zeros(2), pc, cs, u)
    np.testing.assert_array_equal(cs[lay.state_slice("x")], [-1.0, -1.0])
    np.testing.assert_array_equal(u, [-3.0, -3.0])
    # unspecialised, the placeholder refuses to run
    with pytest.raises(CompilationError, match="without its layout constants"):
        demo_control(0.0, np.zeros(2), np.zeros(2), pc, cs, u)


def test_kernels_refuse_a_constant_the_layout_does_not_define():
    lay = DEMO.bind({"m": 1, "nf": 1})
    with pytest.raises(CompilationError, match="'o_missing'"):
        lay.kernels(demo_control, demo_control, demo_unknown, demo_control)
    kern = lay.kernels(demo_control, demo_control, demo_control, demo_control)
    assert set(kern) == {"ctrl_init", "ctrl_sample", "ctrl_control", "ctrl_advance"}
    assert kern["ctrl_control"].constants == lay.constants


def test_library_controllers_state_the_protocol_and_a_partial_one_is_refused():
    from l1coord.analysis.equivalent import EquivalentLinearController
    from l1coord.l1 import (
        L1OutputFeedback,
        L1ProjectionStateFeedback,
        L1StateFeedback,
        MRACController,
        NominalController,
    )
    from l1coord.l1.mrac import MRACVelocityController
    from l1coord.ltv import LTVController
    from l1coord.sim.controller import AbstractController

    for cls in (
        EquivalentLinearController,
        L1OutputFeedback,
        L1ProjectionStateFeedback,
        L1StateFeedback,
        MRACController,
        MRACVelocityController,
        NominalController,
        LTVController,
    ):
        assert issubclass(cls, AbstractController), cls
        assert not getattr(cls, "__abstractmethods__", None), cls

    class KernelsOnly(AbstractController):
        def kernels(self):
            return {}

    with pytest.raises(TypeError, match="abstract"):
        KernelsOnly()


def test_a_state_block_may_be_recorded_under_a_label():
    lay = Layout(
        name="labelled",
        sizes=("p",),
        params=(),
        state=(("x_des", "p", "output", "y_des"), ("work", "p"), ("empty", 0, "state")),
    ).bind({"p": 3})
    # recorded under its label, at the block's place; empty blocks are not recorded
    assert lay.state_layout() == {"y_des": (0, 3, "output")}
    assert lay.constants["s_x_des"] == 0 and lay.constants["s_work"] == 3
