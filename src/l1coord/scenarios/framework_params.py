"""Parameters of the framework scenarios and the heterogeneous agent groups they run.

The trackers' and the stepping parameters every scenario on the chapter-5 framework
declares (:func:`tracker_params`), the two groups of uncertain agents
(:func:`group_params`, :func:`make_agents`, drawn by
:func:`~l1coord.models.agents.heterogeneous`) and the uncertain parameters of a Monte
Carlo run; the runner is :mod:`l1coord.scenarios.framework_scenarios`.
"""

from __future__ import annotations

import numpy as np

from ..errors import ValidationError, describe
from ..framework.network import ActuatorModel, CommModel, SensorModel
from ..models.agents import InternalDynamicsAgent, NonAffineAgent, VaryingGainAgent, heterogeneous
from .network import animation_params
from .spec import Param, UncertainParameter

__all__ = [
    "tracker_params",
    "scale_params",
    "network_params",
    "network_models",
    "group_params",
    "make_agents",
    "agent_seed",
    "UNCERTAIN_GROUP",
]


def agent_seed(values: dict, seed: int | None) -> int:
    """Seed of the agent draw: the parameter ``agent_seed`` for ``seed=None``, else drawn
    from ``SeedSequence(seed, spawn_key=(2,))``."""
    if seed is None:
        return int(values["agent_seed"])
    return int(np.random.SeedSequence(int(seed), spawn_key=(2,)).generate_state(1)[0])


# ------------------------------------------------------------------------- parameters
def tracker_params(*, t_final: float, frames: int = 100, fps: float = 10.0) -> dict:
    """Parameters shared by every framework scenario (trackers, stepping, records, animation)."""
    return {
        "t_final": Param(t_final, "float", "horizon [s]", our_choice=True),
        "T_s": Param(1e-4, "float", "adaptation period of the L1 tracker [s]", our_choice=True),
        "h": Param(
            None,
            "float",
            "integration step [s]; T_s by default (T_s must be a multiple of h)",
            our_choice=True,
        ),
        "a_m": Param(
            -10.0,
            "float",
            "target velocity dynamics A_m = a_m I of every tracker (Hurwitz: a_m < 0)",
            our_choice=True,
        ),
        "k": Param(100.0, "float", "L1 filter gain k of C(s) = -(sI - kW)^-1 kW", our_choice=True),
        "w": Param(-1.0, "float", "L1 filter W = w I (Hurwitz: w < 0)", our_choice=True),
        "K_q": Param(
            2.0, "float", "position gain of y* = p_id + K_q (q_id - q) [1/s]", our_choice=True
        ),
        "mrac_gamma": Param(
            10.0, "float", "MRAC adaptation gain (affine groups only)", our_choice=True
        ),
        "record_dt": Param(
            0.01, "float", "recording interval [s] (a multiple of h)", our_choice=True
        ),
        **animation_params(frames, fps),
        **network_params(),
        "animation_tracker": Param(
            "l1",
            "str",
            "tracker whose real agents the animation draws over their ideal agents",
            choices=("l1", "nominal", "mrac"),
            our_choice=True,
        ),
    }


def scale_params(*, ideal_every: int, trackers: str) -> dict:
    """Parameters of the large-swarm scenarios: the multirate ideal step, the loop's
    parallel mode and which trackers run."""
    return {
        "ideal_every": Param(
            ideal_every,
            "int",
            "multirate: the ideal network steps by H = ideal_every * h, the trackers read "
            "it by cubic Hermite interpolation (1: single rate)",
            our_choice=True,
        ),
        "parallel": Param(
            "auto",
            "str",
            "per-agent work on all Numba threads: auto (from a few hundred agents), on, "
            "off (the results are the same bit for bit; only the time differs)",
            choices=("auto", "on", "off"),
        ),
        "trackers": Param(
            trackers,
            "str",
            "trackers run: all, or l1+nominal",
            choices=("all", "l1+nominal"),
            our_choice=True,
        ),
    }


def network_params() -> dict:
    """The network, sensor and actuator settings of every framework scenario (defaults:
    the perfect network, exact sensors, ideal actuators; see
    :mod:`l1coord.framework.network`)."""
    return {
        "exchange": Param(
            "ideal",
            "str",
            "what the agents exchange and the law reads: ideal states or measured real states",
            choices=("ideal", "real"),
        ),
        "T_c": Param(None, "float", "broadcast period [s]; every ideal step h by default"),
        "clock_offsets": Param(
            "none",
            "str",
            "per-agent broadcast clock phases: none, or random in [0, T_c) from comm_seed",
            choices=("none", "random"),
        ),
        "tau": Param(0.0, "float", "constant delay on every link [s]"),
        "delay_jitter": Param(
            "none",
            "str",
            "random delay added to tau: uniform(0, jitter_scale) or exponential(jitter_scale)",
            choices=("none", "uniform", "exponential"),
        ),
        "jitter_scale": Param(0.0, "float", "width or mean of the jitter [s]"),
        "max_delay": Param(
            None, "float", "messages delayed beyond this are discarded [s] (see CommModel)"
        ),
        "loss": Param(
            "bernoulli",
            "str",
            "loss process of every link",
            choices=("bernoulli", "gilbert_elliott"),
        ),
        "p_loss": Param(0.0, "float", "Bernoulli loss probability per message"),
        "p_gb": Param(0.0, "float", "Gilbert-Elliott probability good -> bad per message"),
        "p_bg": Param(1.0, "float", "Gilbert-Elliott probability bad -> good per message"),
        "p_loss_good": Param(0.0, "float", "Gilbert-Elliott loss probability, good state"),
        "p_loss_bad": Param(1.0, "float", "Gilbert-Elliott loss probability, bad state"),
        "hold": Param(
            "zoh",
            "str",
            "what a receiver uses between messages: the last one, or it extrapolated by its "
            "velocity",
            choices=("zoh", "extrapolate"),
        ),
        "delay_form": Param(
            "neighbours",
            "str",
            "only neighbours' states delayed, or the agent's own state delayed by tau too",
            choices=("neighbours", "self"),
        ),
        "comm_seed": Param(0, "int", "seed of the losses, jitter and clock offsets"),
        "sigma_q": Param(0.0, "float", "std of the measured position's noise [m]"),
        "sigma_v": Param(0.0, "float", "std of the measured velocity's noise [m/s]"),
        "sensor_seed": Param(0, "int", "seed of the measurement noise"),
        "u_max": Param(None, "float", "actuator saturation |u_a| <= u_max; none by default"),
        "rate_max": Param(None, "float", "actuator rate limit |du_a/dt| <= rate_max; none"),
        "input_delay": Param(
            None, "float", "delay between every tracker's output and its agent [s]; none"
        ),
    }


def network_models(values: dict) -> dict:
    """The :class:`~l1coord.framework.Framework` keywords ``comm``, ``sensors``,
    ``actuators`` and ``exchange`` of ``values`` (``None`` for a perfect part, so the
    defaults run the perfect loop)."""
    comm = CommModel(
        T_c=values["T_c"],
        clock_offsets=None if values["clock_offsets"] == "none" else values["clock_offsets"],
        tau=values["tau"],
        jitter=values["delay_jitter"],
        jitter_scale=values["jitter_scale"],
        max_delay=values["max_delay"],
        loss=values["loss"],
        p_loss=values["p_loss"],
        p_gb=values["p_gb"],
        p_bg=values["p_bg"],
        p_loss_good=values["p_loss_good"],
        p_loss_bad=values["p_loss_bad"],
        hold=values["hold"],
        delay_form=values["delay_form"],
        seed=values["comm_seed"],
    )
    sensors = SensorModel(
        sigma_q=values["sigma_q"], sigma_v=values["sigma_v"], seed=values["sensor_seed"]
    )
    actuators = ActuatorModel(u_max=values["u_max"], rate_max=values["rate_max"])
    return {
        "comm": None if comm == CommModel() else comm,
        "sensors": None if sensors.is_exact else sensors,
        "actuators": None if actuators.is_ideal else actuators,
        "exchange": values["exchange"],
    }


def group_params(group: str) -> dict:
    """Parameters of the heterogeneous agent group ``"affine"`` or ``"nonaffine"``.

    ``"affine"`` alternates :class:`~l1coord.models.agents.VaryingGainAgent` (even
    indices) and :class:`~l1coord.models.agents.InternalDynamicsAgent` (odd);
    ``"nonaffine"`` alternates :class:`~l1coord.models.agents.NonAffineAgent` and
    :class:`~l1coord.models.agents.InternalDynamicsAgent`.  Every float
    coefficient of each agent is scaled by an independent factor in
    ``[1 - spread, 1 + spread]``.
    """
    common = {
        "agent_seed": Param(
            5, "int", "seed of the heterogeneous agent draw for seed=None", our_choice=True
        ),
        "spread": Param(
            0.25,
            "float",
            "heterogeneity: every agent coefficient scaled by uniform(1 - spread, 1 + spread)",
            our_choice=True,
        ),
        "internal_coupling": Param(
            1.0,
            "float",
            "InternalDynamicsAgent e: gain of the unmeasured internal state in v'",
            our_choice=True,
        ),
        "internal_gain": Param(
            2.0, "float", "InternalDynamicsAgent b: input gain (the nominal B_nom)", our_choice=True
        ),
    }
    if group == "affine":
        common.update(
            {
                "gain_variation": Param(
                    0.5,
                    "float",
                    "VaryingGainAgent g1: relative amplitude of "
                    "the time-varying input gain (nominal model: g0)",
                    our_choice=True,
                ),
                "drag": Param(0.3, "float", "VaryingGainAgent quadratic drag c_d", our_choice=True),
                "disturbance": Param(
                    1.0, "float", "VaryingGainAgent d_0 of d_0 sin(q) cos(v)", our_choice=True
                ),
                "bias": Param(
                    0.5, "float", "VaryingGainAgent constant disturbance d_1", our_choice=True
                ),
            }
        )
    elif group == "nonaffine":
        common.update(
            {
                "input_gain": Param(
                    5.0,
                    "float",
                    "NonAffineAgent b of (b + cos(v u)) u (the nominal B_nom)",
                    our_choice=True,
                ),
                "disturbance": Param(1.0, "float", "NonAffineAgent e of e sin(q)", our_choice=True),
                "bias": Param(
                    0.5, "float", "NonAffineAgent constant disturbance c", our_choice=True
                ),
                "internal_gain_nonaffine": Param(
                    0.5, "float", "NonAffineAgent g of g tanh(z)", our_choice=True
                ),
            }
        )
    else:
        raise ValidationError(describe("group", "'affine' or 'nonaffine'", group))
    return common


#: Uncertain parameters shared by both groups (Monte Carlo).
UNCERTAIN_GROUP = (
    UncertainParameter("spread", "uniform", 0.1, 0.4, "heterogeneity of the group (our choice)"),
    UncertainParameter(
        "disturbance", "uniform", 0.5, 1.5, "position-dependent disturbance amplitude (our choice)"
    ),
)


def make_agents(values: dict, group: str, n: int, seed: int | None) -> list:
    """The heterogeneous group of ``n`` agents in the plane (see :func:`group_params`)."""
    s = agent_seed(values, seed)
    spread = values["spread"]
    other = InternalDynamicsAgent(
        dim=2, a=1.0, b=values["internal_gain"], c=0.3, e=values["internal_coupling"], lam=2.0
    )
    if group == "affine":
        first = VaryingGainAgent(
            dim=2,
            g0=1.0,
            g1=values["gain_variation"],
            omega=0.5,
            drag=values["drag"],
            d0=values["disturbance"],
            d1=values["bias"],
        )
    else:
        first = NonAffineAgent(
            dim=2,
            a=1.0,
            b=values["input_gain"],
            c=values["bias"],
            e=values["disturbance"],
            g=values["internal_gain_nonaffine"],
        )
    a = heterogeneous(first, n, seed=s, spread=spread)
    b = heterogeneous(other, n, seed=s + 1, spread=spread)
    return [a[i] if i % 2 == 0 else b[i] for i in range(n)]
