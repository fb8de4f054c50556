"""Matrix and size validation: ragged input, complex input, NumPy integers as sizes."""

import warnings

import numpy as np
import pytest

from l1coord._validate import as_array, as_square, as_vector
from l1coord.errors import ParameterTypeError, ShapeError
from l1coord.filters import chapter2_filter
from l1coord.graphs import FixedTopology, cycle, random_connected
from l1coord.lti import StateSpace, TransferFunction
from l1coord.models import Plant
from l1coord.references import Sinusoid

RAGGED = [[-1.0, 0.0], [0.0]]


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: StateSpace(RAGGED, [[1.0], [1.0]], [[1.0, 0.0]]), "A"),
        (lambda: StateSpace([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0, 2.0]], [[1.0, 0.0]]), "B"),
        (lambda: StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0], []]), "D"),
        (lambda: chapter2_filter(10.0, RAGGED), "W"),
        (lambda: FixedTopology([[0.0, 1.0], [1.0]]), "adjacency"),
        (lambda: TransferFunction([[1.0], [1.0, 2.0]], [1.0, 1.0]), "num"),
        (lambda: as_square("M", RAGGED), "M"),
        (lambda: as_vector("v", [1.0, [2.0, 3.0]]), "v"),
    ],
)
def test_ragged_matrix_is_a_named_shape_error(build, name):
    with pytest.raises(ShapeError, match=f"argument '{name}': expected a rectangular") as info:
        build()
    assert isinstance(info.value, ValueError)
    # the message says where the rows differ
    assert f"{name}[" in str(info.value)


def test_ragged_detail_points_at_the_first_bad_row():
    with pytest.raises(ShapeError) as info:
        as_array("X", [[1.0, 2.0], [3.0, 4.0], [5.0]])
    assert "X[2] is of shape (1,) but X[0] is of shape (2,)" in str(info.value)
    with pytest.raises(ShapeError) as info:
        as_array("X", [[1.0, 2.0], [3.0, [4.0]]])
    assert "X[1][1] is of shape (1,) but X[1][0] is a scalar" in str(info.value)


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: StateSpace([[-1.0 + 0.5j]], [[1.0]], [[1.0]]), "A"),
        (lambda: StateSpace(np.array([[-1.0]], complex), [[1.0]], [[1.0]]), "A"),  # imag 0 too
        (lambda: StateSpace([[-1.0]], [[1.0]], [[1.0]], [[1j]]), "D"),
        (lambda: chapter2_filter(10.0, -np.eye(2) + 1e-3j), "W"),
        (lambda: FixedTopology(np.array([[0.0, 1.0], [1.0 + 1j, 0.0]])), "adjacency"),
        (lambda: TransferFunction([1.0], [1.0, 2.0 + 1j]), "den"),
        (lambda: as_array("x", np.complex128(2.0)), "x"),
        (lambda: as_array("x", [np.array([1.0]), np.array([2j])]), "x"),
        (
            lambda: Plant(
                f=lambda t, x, u, p: x, n_states=1, n_inputs=1, output=(0,), params=[1.0 + 2j]
            ),
            "params",
        ),
    ],
)
def test_complex_matrix_is_refused_not_made_real(build, name):
    # Under the suite's warnings-as-errors a silent cast would surface as ComplexWarning;
    # the refusal must be the library's own error, naming the argument.
    with pytest.raises(ParameterTypeError, match=f"argument '{name}'") as info:
        build()
    assert "complex values are refused" in str(info.value)
    assert isinstance(info.value, TypeError)


def test_complex_cast_would_have_been_silent_without_warnings_filter():
    # With default warning filters NumPy alone drops the imaginary part; ours refuses.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
        assert np.array(np.array([1 + 2j]), dtype=float)[0] == 1.0
        with pytest.raises(ParameterTypeError):
            StateSpace(np.array([[-1 + 2j]]), [[1.0]], [[1.0]])


def test_real_input_still_accepted_in_every_form():
    ss = StateSpace([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1.0], [1.0, 0.0])  # vector B and C
    assert (ss.n_states, ss.n_inputs, ss.n_outputs) == (2, 1, 1)
    assert ss.B.shape == (2, 1) and ss.C.shape == (1, 2)
    assert as_square("s", 3.0).shape == (1, 1)
    assert as_vector("v", 3.0).tolist() == [3.0]
    assert as_array("i", np.arange(3)).dtype == np.float64
    with pytest.raises(ShapeError, match="'B'"):
        StateSpace([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1.0, 1.0], [1.0, 0.0])


@pytest.mark.parametrize("integer", [np.int64, np.int32, np.uint8])
def test_numpy_integers_accepted_as_sizes(integer):
    ref = Sinusoid(size=integer(3))
    assert ref.size == 3 and type(ref.size) is int
    assert ref([0.0, 0.5]).shape == (2, 3)
    assert cycle(integer(4)).n == 4
    assert random_connected(integer(5), 0.2, seed=1).n == 5
    plant = Plant(
        f=lambda t, x, u, p: -x, n_states=integer(2), n_inputs=integer(1), output=(integer(0),)
    )
    assert type(plant.n_states) is int and type(plant.n_inputs) is int
    assert plant.x0.shape == (2,)


def test_numpy_integer_sizes_of_agents_and_sweeps():
    from l1coord.models.agents import UserAgent
    from l1coord.sweeps.execute import _positive

    def f(t, x, u, p):
        return u

    agent = UserAgent(
        f=f, dim=np.int64(2), n_internal=np.int64(1), nominal=(np.zeros((2, 2)), np.eye(2))
    )
    assert agent.n_internal == 1 and type(agent.n_internal) is int
    assert agent.n_states == 5
    assert _positive("n_workers", np.int64(3)) == 3
    with pytest.raises(ParameterTypeError, match="'n_workers'"):
        _positive("n_workers", np.float64(3.0))
    with pytest.raises(ShapeError, match="'size'"):
        Sinusoid(size=np.float64(2.0))
    with pytest.raises(ShapeError, match="'size'"):
        Sinusoid(size=np.bool_(True))
