"""Low-pass filters: DC gain, step response and exact discretisation against closed forms."""

import numpy as np
import pytest
import scipy.linalg

from l1coord.errors import ValidationError
from l1coord.filters import LowPassFilter, chapter2_filter
from l1coord.lti import StateSpace, TransferFunction


def test_chapter2_filter_scalar_channels():
    k = 80.0
    f = chapter2_filter(k, -np.eye(2))
    np.testing.assert_allclose(f.dc_gain(), np.eye(2), atol=1e-14)
    t = np.linspace(0, 0.1, 11)
    step = f.step_response(t)
    expected = 1.0 - np.exp(-k * t)  # k/(s+k) on each channel
    np.testing.assert_allclose(step, np.column_stack([expected, expected]), atol=1e-12)


def test_chapter2_filter_non_diagonal_w():
    k = 5.0
    W = np.array([[-2.0, 1.0], [0.5, -3.0]])
    f = chapter2_filter(k, W)
    np.testing.assert_allclose(f.dc_gain(), np.eye(2), atol=1e-12)
    t = np.array([0.0, 0.05, 0.3, 1.0])
    # unit step on both inputs: eta(t) = (I - e^(kW t)) 1
    expected = np.array([(np.eye(2) - scipy.linalg.expm(k * W * ti)) @ np.ones(2) for ti in t])
    np.testing.assert_allclose(f.step_response(t), expected, atol=1e-12)


def test_discretisation_matches_expm():
    f = chapter2_filter(80.0, -np.eye(2))
    Ad, Bd = f.discretize(1e-3)
    np.testing.assert_allclose(Ad, np.exp(-80e-3) * np.eye(2), rtol=1e-13)
    np.testing.assert_allclose(Bd, (1 - np.exp(-80e-3)) * np.eye(2), rtol=1e-12)


def test_general_filter_second_order():
    w = 30.0
    f = LowPassFilter(TransferFunction([w**2], [1.0, 1.4 * w, w**2]))
    assert f.size == 1 and f.n_states == 2
    np.testing.assert_allclose(f.dc_gain(), [[1.0]], atol=1e-12)


def test_refuses_bad_filters():
    with pytest.raises(ValidationError, match="'k'"):
        chapter2_filter(0.0, -np.eye(2))
    with pytest.raises(ValidationError, match="'W'.*Hurwitz"):
        chapter2_filter(10.0, np.eye(2))
    with pytest.raises(ValidationError, match="unit DC gain"):
        LowPassFilter(TransferFunction([2.0], [1.0, 1.0]))
    with pytest.raises(ValidationError, match="stable"):
        LowPassFilter(TransferFunction([-1.0], [1.0, -1.0]))
    with pytest.raises(ValidationError, match="strictly proper"):
        LowPassFilter(StateSpace([[-1.0]], [[1.0]], [[0.5]], [[0.5]]))
