"""Your own plant as a plain Python function, under the chapter-2 L1 controller.

A pendulum-like plant with a non-affine input and unmodelled friction:
``x1' = -sin(x1) - 0.3 x1^3 + (2 + 0.5 cos(x1 u)) u``, measured output ``x1``.

    python examples/user_plant.py
"""

import numpy as np

from l1coord.l1 import L1OutputFeedback
from l1coord.models import Plant
from l1coord.references import Sinusoid
from l1coord.sim import simulate


def pendulum(t, x, u, p):
    return np.array([-np.sin(x[0]) - p[0] * x[0] ** 3 + (p[1] + 0.5 * np.cos(x[0] * u[0])) * u[0]])


def main(t_final: float = 5.0) -> float:
    plant = Plant(f=pendulum, n_states=1, n_inputs=1, output=(0,), params=[0.3, 2.0])
    ctrl = L1OutputFeedback(A_m=[[-20.0]], B_m=[[1.0]], W=[[-1.0]], k=60.0, T_s=1e-4)
    res = simulate(
        plant,
        ctrl,
        Sinusoid(size=1, amplitude=0.5, frequency=2.0),
        t_final=t_final,
        record_every=10,
    )
    late = res.time > 1.0
    err = float(np.max(np.abs(res["y"][late] - res["y_des"][late])))
    print(f"max |y - y_des| after 1 s: {err:.4f}")
    return err


if __name__ == "__main__":
    main()
