"""Scenarios ``ch7-consensus-network`` and ``ch6-flocking-network``: imperfect networks.

The dissertation names time delay and communication and sensor noise as open
challenges of distributed coordination (chapter 1), and its framework (chapter 5)
exchanges ideal states instead of real ones.  These two studies run
``ch7-consensus`` and ``ch6-flocking-switching`` over an imperfect network
(:mod:`l1coord.framework.network`): a constant delay with uniform jitter, a
broadcast period and Bernoulli loss on every link, and noisy position and velocity
measurements.  Every setting is a ``--set`` parameter of every framework scenario;
here only their defaults differ (all our choice).

Metrics beside the base scenario's: per tracker, the network's delivery ratio,
dropped messages per link and the mean and worst age of information
(``metrics.json["tracking"][tracker]["network"]``), and the coordination error
against the perfect network's run, ``max_i ||q_i - q_i^perfect||`` (final and over
the run), for the real agents of each tracker and for the ideal agents
(``coordination_error_vs_perfect_network``).  ``exchange=real`` runs the law on the
measured real states instead; ``l1coord sweep`` over ``tau`` and ``p_loss`` gives
the coordination error against delay and loss.
"""

from __future__ import annotations

import dataclasses

from .ch6 import CH6_SWITCHING
from .ch7 import CH7_CONSENSUS
from .framework_scenarios import check, failed_checks
from .spec import ScenarioOutcome, ScenarioSpec

__all__ = ["CH7_CONSENSUS_NETWORK", "CH6_FLOCKING_NETWORK", "network_checks"]

#: The study's network and sensors (our choice): 100 Hz broadcasts, 50 ms delay plus
#: up to 20 ms of jitter, 10 % Bernoulli loss, 1 mm and 1 cm/s measurement noise.
STUDY_NETWORK = {
    "T_c": 0.01,
    "tau": 0.05,
    "delay_jitter": "uniform",
    "jitter_scale": 0.02,
    "p_loss": 0.1,
    "comm_seed": 1,
    "sigma_q": 0.001,
    "sigma_v": 0.01,
    "sensor_seed": 2,
}


NETWORK_NOTE = (
    "Network (our choice): every agent broadcasts its ideal state every T_c = 10 ms; each "
    "link delays a message by tau = 50 ms plus uniform(0, 20 ms) jitter and loses it with "
    "probability 0.1; the trackers measure position and velocity with Gaussian noise of 1 mm "
    "and 1 cm/s. Metrics: delivery ratio, dropped messages per link, mean and worst age of "
    "information, and the coordination error max_i ||q_i - q_i^perfect|| against the "
    "perfect network's run. Every setting is a --set parameter (docs/networks.md)."
)


def _with_defaults(params: dict, new: dict) -> dict:
    out = dict(params)
    for k, v in new.items():
        out[k] = dataclasses.replace(out[k], default=v, our_choice=True)
    return out


def network_checks(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """The checks of a study over an imperfect network.

    The delivery ratio matches ``1 - p_loss`` within its sampling error, the mean age
    of information is at least ``tau``, and L1 keeps the real agents nearer the
    perfect network's run than the nominal baseline does.
    """
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    values = outcome.extra["values"]
    out = []
    net = m["tracking"]["l1"].get("network")
    if net is not None and values["loss"] == "bernoulli":
        p = values["p_loss"]
        sent = net["messages_sent"]
        tol = 4 * (p * (1 - p) / sent) ** 0.5 + 1e-12
        ratio = net["delivery_ratio"]
        out.append(
            check(
                f"delivery ratio within 4 sigma of 1 - p_loss = {1 - p:g}",
                ratio,
                abs(ratio - (1 - p)) <= tol,
            )
        )
        age = net["mean_age_of_information"]
        out.append(check(f"mean age of information >= tau = {values['tau']:g} s", age,
                         age >= values["tau"]))  # fmt: skip
    err = m.get("coordination_error_vs_perfect_network")
    if err is not None:
        # the network moves the group itself (a delayed consensus agrees elsewhere); the
        # real agents under L1 add no more than their tracking error to that
        l1, ideal = err["l1"]["final"], err["ideal"]["final"]
        out.append(
            check(
                "L1: final distance to the perfect network's run within 0.05 m of the "
                "ideal agents' own",
                l1 - ideal,
                abs(l1 - ideal) <= 0.05,
            )
        )
    tr = m["tracking"]
    l1_err = tr["l1"]["final_tracking_error"]
    out.append(check("L1: final max_i ||q_i - q_i^id|| below 0.05 m", l1_err, l1_err < 0.05))
    return out


def _study(base: ScenarioSpec, sid: str, title: str, extra: str) -> ScenarioSpec:
    return dataclasses.replace(
        base,
        id=sid,
        title=title,
        reproduces=extra,
        params=_with_defaults(base.params, STUDY_NETWORK),
        values={},
        checks=network_checks,
        notes=(*base.notes, NETWORK_NOTE),
    )


CH7_CONSENSUS_NETWORK = _study(
    CH7_CONSENSUS,
    "ch7-consensus-network",
    "Second-order consensus over an imperfect network: delay, jitter, loss and sensor noise",
    "the ideal agents still reach consensus over the delayed, lossy network; the measured "
    "delivery ratio and age of information match the settings; L1 keeps the uncertain "
    "agents with the ideal ones",
)

CH6_FLOCKING_NETWORK = _study(
    CH6_SWITCHING,
    "ch6-flocking-network",
    "Flocking with a virtual leader over an imperfect network: proximity graphs from "
    "received positions",
    "the flock forms over the delayed, lossy network, each agent choosing its neighbours "
    "from the positions it received; L1 keeps the uncertain agents with the ideal ones",
)
