"""pycma's own CMA-ES trains the simulated WAM through ask/tell (docs/ask_tell.md).
Usage: scripts/netns_run.sh .venv/bin/python examples/ask_tell_pycma.py OUT [ITERATIONS] [BATCH] [FINAL_SERVES]"""
import sys

import cma

from learner.wam.train.ask_tell import WamArm

out, *given = sys.argv[1:]
iterations, batch, serves = [int(a) for a in given] + [20, 12, 50][len(given):]
with WamArm(out, batch=batch, workers=2, seed=1, optimiser="pycma") as arm:
    es = cma.CMAEvolutionStrategy(arm.theta0, 1.0, {"popsize": batch, "CMA_stds": arm.sigma0, "seed": 1, "verbose": -9})
    for _ in range(iterations):
        thetas = es.ask()                      # a batch of θ from pycma
        rewards = arm.evaluate(thetas)         # played on the arm, stored, checked
        es.tell(thetas, list(-rewards))        # pycma minimises: cost = -reward
        print(f"iteration {arm.iteration}: return rate {arm.last_stats['return_rate']:.0%}")
    final = arm.evaluate_final(es.result.xfavorite, n=serves)
    print(f"pycma's mean: {final['return_rate']:.0%} of {serves} fresh serves returned")
