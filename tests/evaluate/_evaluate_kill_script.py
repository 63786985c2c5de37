"""Evaluate 40 designs into a store, batch size 4, logging one line per simulated design.

Usage: python _evaluate_kill_script.py STORE LOG TAG SLEEP

Run by test_evaluate_resume.py, which kills it with SIGKILL part-way and runs it again.
"""

import sys
import time

from _evaluate_helpers import SHORT, aiming_variants

from tnmjx.evaluate import EvaluateConfig, evaluate, key_of
from tnmjx.sim import simulate


class LoggingSimulator:
    def __init__(self, log, tag, sleep):
        self.log, self.tag, self.sleep = log, tag, sleep

    def __call__(self, shape_model, designs, scenario, sim_config):
        out = simulate(shape_model, designs, scenario, sim_config)
        with open(self.log, "a") as fh:
            for d in designs:
                fh.write(f"{self.tag} {key_of(d, scenario, sim_config)}\n")
        time.sleep(self.sleep)  # leave the killer time between commits
        return out


def main():
    store, log, tag, sleep = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    res = evaluate(aiming_variants(40), config=EvaluateConfig(sim=SHORT, max_batch=4), store=store,
                   simulate_fn=LoggingSimulator(log, tag, sleep))
    print(f"done {len(res)} simulated {res.simulated}")


if __name__ == "__main__":
    main()
