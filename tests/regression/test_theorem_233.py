"""Theorem 2.3.3: the error to the desired system shrinks as T_s -> 0 and k -> infinity.

``max |y - y_des|`` after the transient on the section-2.4 example.  The
theorem's claim is the monotone decrease, asserted here (not a slope).  The
values 0.063, 0.0127, 0.0064, 0.0019 for k = 20, 80, 160, 640 at small T_s (and
the error floor set by k = 80 below T_s = 1e-4) are a regression snapshot: they
were measured with this library, not taken from the dissertation, which prints
no such numbers.  Matching them to 10 % catches a change of behaviour; it does
not confirm correctness.
"""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.metrics import error_after
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate


def _error(**overrides):
    spec = scenarios.make("ch2-mimo", **overrides)
    plant, ctrl, ref = build_ch2(dict(spec.values))
    res = simulate(plant, ctrl, ref, t_final=spec["t_final"], h=spec["h"], record_every=10)
    return error_after(res.time, res["y"], res["y_des"], after=2.0)


@pytest.mark.slow
def test_error_falls_as_k_grows():
    ks = [20.0, 80.0, 160.0, 640.0]
    errs = [_error(k=k, T_s=1e-5) for k in ks]
    print("k:", ks, "max |y - y_des| after 2 s:", errs)
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    np.testing.assert_allclose(errs, [0.063, 0.0127, 0.0064, 0.0019], rtol=0.1)


@pytest.mark.slow
@pytest.mark.parametrize("k", [80.0, 640.0])
def test_error_falls_as_T_s_shrinks_with_fixed_step(k):
    T_ss = [1e-3, 1e-4, 1e-5]
    errs = [_error(k=k, T_s=T_s, h=1e-5) for T_s in T_ss]
    print(f"k = {k}: T_s:", T_ss, "errors:", errs)
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    if k == 80.0:
        # the floor set by k dominates below T_s = 1e-4: the last step gains little
        assert errs[1] / errs[2] < 1.5 < errs[0] / errs[1]
