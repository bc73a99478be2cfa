"""Cluster unlabelled demonstrations into behaviours with IRL (thesis Ch. 3, Sec. 3.7).

    python examples/05_cluster_demonstrations.py [--per-expert 25] [--algorithm nonparametric]

Four experts move on a 15 x 15 slippery grid with different state-independent habits
(right/up, up/left, left/down, right/down).  Their demonstrations are mixed together without
labels.  Behaviour-clustering IRL finds the clusters and a reward (and maximum-entropy
policy) per cluster: ``bcirl`` with a known number of clusters (EM, Algorithm 3), or
``nonparametric_bcirl`` that also finds how many there are (Chinese restaurant process,
Algorithm 4).  The clustering is scored against the true experts with the adjusted Rand
index (1 = the same partition).
"""

from __future__ import annotations

import argparse

import numpy as np

from ltlrl import irl
from ltlrl.envs import experts


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-expert", type=int, default=25, help="demonstrations per expert")
    parser.add_argument("--length", type=int, default=30, help="actions per demonstration")
    parser.add_argument("--algorithm", choices=["nonparametric", "parametric"],
                        default="nonparametric")
    parser.add_argument("--max-iter", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    # The same seeding as docs/tutorial.md (data and algorithm both from --seed), so that
    # the defaults print what the tutorial says: 4 clusters, adjusted Rand index 1.000.
    mdp = experts.grid_mdp()                                # 15 x 15, slip 0.1
    features = experts.action_features(mdp.n_states)        # phi(s, a) = e_a, (S, A, 4)
    data = experts.generate_demonstrations(seed=args.seed, n_per_expert=args.per_expert,
                                           length=args.length)
    demos = [irl.Trajectory(s, a) for s, a in data.pairs()]
    print(f"{len(demos)} demonstrations of {args.length} steps from "
          f"{len(experts.EXPERT_POLICIES)} experts (labels hidden from the algorithm)")

    if args.algorithm == "parametric":
        result = irl.bcirl(mdp, features, demos, gamma=experts.GAMMA, n_clusters=4,
                           seed=args.seed, max_iter=args.max_iter, progress=not args.quiet)
    else:
        result = irl.nonparametric_bcirl(mdp, features, demos, gamma=experts.GAMMA, alpha=3.0,
                                         seed=args.seed, max_iter=args.max_iter,
                                         progress=not args.quiet)
    labels = np.asarray(result.labels)
    ari = irl.adjusted_rand_index(data.expert, labels)
    print(f"{args.algorithm}: {result.n_clusters} clusters, adjusted Rand index {ari:.3f}"
          f"{'' if result.converged else ' (stopped by --max-iter, not converged)'}")
    for j in np.unique(labels):
        # the cluster's policy, averaged over the states its demonstrations visit
        visited = data.states[labels == j, :-1].ravel()
        pol = result.policies[j][visited].mean(axis=0)
        truth = np.bincount(data.expert[labels == j], minlength=4)
        print(f"  cluster {j}: {int((labels == j).sum()):3d} demonstrations, experts "
              f"{truth.tolist()}, policy right/up/left/down = "
              + " ".join(f"{p:.2f}" for p in pol))
    return {"result": result, "ari": ari, "truth": data.expert}


if __name__ == "__main__":
    main()
