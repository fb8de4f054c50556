"""Phi(T) = integral_0^T e^(A (T - tau)) d tau against closed forms and quadrature."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from l1coord.errors import ShapeError, ValidationError
from l1coord.l1 import phi, phi_inverse


def _quadrature(A, T):
    val, _ = scipy.integrate.quad_vec(
        lambda tau: scipy.linalg.expm(A * (T - tau)), 0.0, T, epsrel=1e-12, epsabs=1e-14
    )
    return val


def test_diagonal_closed_form():
    a = np.array([-100.0, -3.0, 0.5])
    T = 1e-3
    expected = np.diag((np.exp(a * T) - 1.0) / a)
    np.testing.assert_allclose(phi(np.diag(a), T), expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    "A",
    [
        np.array([[-2.0, 1.0], [-3.0, -1.5]]),  # non-diagonal, Hurwitz
        np.array([[0.0, 1.0], [0.0, 0.0]]),  # singular (double integrator)
        np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 0.0], [0.5, -1.0, -4.0]]),  # singular, non-Hurwitz
    ],
)
def test_against_quadrature(A):
    T = 0.37
    np.testing.assert_allclose(phi(A, T), _quadrature(A, T), rtol=1e-10, atol=1e-13)


def test_singular_a_closed_form():
    # for A nilpotent (A^2 = 0): Phi(T) = T I + A T^2 / 2
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    T = 0.7
    np.testing.assert_allclose(phi(A, T), T * np.eye(2) + A * T**2 / 2, rtol=1e-14, atol=1e-15)


def test_inverse_and_nonsingular_identity():
    A = np.array([[-2.0, 1.0], [-3.0, -1.5]])
    T = 0.1
    np.testing.assert_allclose(phi_inverse(A, T) @ phi(A, T), np.eye(2), atol=1e-12)
    # for nonsingular A, Phi = A^-1 (e^(A T) - I)
    np.testing.assert_allclose(
        phi(A, T), np.linalg.solve(A, scipy.linalg.expm(A * T) - np.eye(2)), rtol=1e-12
    )


def test_inverse_refuses_singular_phi():
    T = 0.5
    w = 2 * np.pi / T  # eigenvalues +-j 2 pi / T make Phi(T) singular
    A = np.array([[0.0, w], [-w, 0.0]])
    with pytest.raises(ValidationError, match="Phi"):
        phi_inverse(A, T)


def test_bad_arguments():
    with pytest.raises(ShapeError, match="'A'"):
        phi(np.ones((2, 3)), 0.1)
    with pytest.raises(ValidationError, match="'T'"):
        phi(np.eye(2), 0.0)
    with pytest.raises(ValidationError, match="'T'"):
        phi(np.eye(2), -1e-3)
