"""Run the section-2.4 example from Python and print the tracking error.

python examples/ch2_quickstart.py [t_final]
"""

import sys

from l1coord import scenarios


def main(t_final: float = 10.0) -> dict:
    spec = scenarios.make("ch2-mimo", t_final=t_final)
    outcome = scenarios.run(spec)
    err = outcome.metrics["max_abs_y_minus_r_after_transient"]
    print(f"{spec.id}: {outcome.status}; max |y - r| after the transient: {err}")
    return outcome.metrics


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
