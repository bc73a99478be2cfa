"""``ltlrl cluster``: non-parametric behaviour clustering of demonstrations on a grid map.

:func:`cluster_demonstrations` loads demonstrations (JSON Lines, ``{"states": [...],
"actions": [...]}`` per line, states of the map's grid world), builds the grid world of an
ASCII map, optionally composes it with an LTL task (the clustering then runs on the product
MDP: ``irl.lift`` runs the automaton along the demonstrations, and every feature is
replicated per automaton state, see "Product features" below), runs
:func:`ltlrl.irl.nonparametric_bcirl` (Algorithm 4) and writes

- ``clusters.json``: the number of clusters, each demonstration's cluster and
  responsibilities, the cluster weights, reward weights ``theta``, log-likelihoods, history;
- ``rewards.npz`` / ``policies.npz``: the clusters' rewards ``(K, S, A)`` and policies
  ``(K, S, A)`` (numpy archives, no pickle);
- ``responsibilities.png``: ``P(c_j | tau^i)`` against the demonstration index (Fig. 3.1).

Feature sets (``features``): ``"actions"`` (action indicators, the grid experiment of Sec.
3.7), ``"states"`` (state indicators), ``"state-actions"``, ``"labels"`` (indicators of the
atoms holding in the state reached, plus the actions), or the path of a ``.npy`` file with an
``(S, A, d)`` or ``(S, d)`` array over the map's states.

Product features (``spec`` given). With ``d`` MDP features ``phi(s, a)`` and an automaton of
``n_q`` states, the product's features are ``(S_p, A, d * n_q)``: column ``q * d + i`` is
``phi_i(s, a)`` in the product states ``(s, q)`` and 0 in all others (one block of ``d``
columns per automaton state ``q``, blocks of automaton states that the product does not reach
stay zero). So every cluster has a separate reward, ``theta_q``, for every stage of the task:
two behaviours that do the same things over a whole demonstration, but at different stages
(up before a region and right after it, or the other way round), get different rewards,
which no reward over the MDP's features can express. ``clusters.json`` lists the blocks
(``product_feature_blocks``: automaton state, columns, accepting, rejecting, number of product
states). The price is ``n_q`` times as many reward weights per cluster (with ``"actions"``
on a three-state task: 12 instead of 4), which the split-merge moves charge for (an AICc
price per cluster): features that already need many weights on the MDP
(``"state-actions"``) leave too few demonstrations per weight once replicated.
``docs/task_clustering.md`` measures which features separate which behaviours.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import LabelledMDP

__all__ = ["FEATURE_SETS", "ClusterReport", "grid_features", "load_feature_file",
           "cluster_demonstrations"]

FEATURE_SETS = ("actions", "states", "state-actions", "labels")


@dataclass(frozen=True)
class ClusterReport:
    """What :func:`cluster_demonstrations` found (and the files it wrote)."""

    n_clusters: int
    sizes: list[int]
    labels: list[int]
    log_likelihood: float
    on_product: bool
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        where = "product MDP" if self.on_product else "MDP"
        return (f"{self.n_clusters} clusters on the {where}, sizes {self.sizes}, "
                f"log-likelihood {self.log_likelihood:.6g}")


def grid_features(mdp: LabelledMDP, kind: str) -> np.ndarray:
    """Features ``(S, A, d)`` of a named feature set (see the module docstring)."""
    S, A = mdp.n_states, mdp.n_actions
    if kind == "actions":
        return np.broadcast_to(np.eye(A), (S, A, A)).copy()
    if kind == "states":
        return np.broadcast_to(np.eye(S)[:, None, :], (S, A, S)).copy()
    if kind == "state-actions":
        return np.eye(S * A).reshape(S, A, S * A)
    if kind == "labels":
        atoms = sorted(mdp.atoms)
        lab = np.array([[a in mdp.labels[s] for a in atoms] for s in range(S)], dtype=float)
        # expected label of the next state, per (s, a), and the action indicators
        nxt = (mdp.transitions @ lab).reshape(S, A, len(atoms)) if atoms else np.zeros((S, A, 0))
        return np.concatenate([nxt, np.broadcast_to(np.eye(A), (S, A, A))], axis=2)
    path = Path(kind)
    if path.suffix == ".npy":
        arr = load_feature_file(path)
        if arr.ndim == 2 and arr.shape[0] == S:
            arr = np.broadcast_to(arr[:, None, :], (S, A, arr.shape[1])).copy()
        if arr.ndim != 3 or arr.shape[:2] != (S, A):
            raise ValueError(f"Expected features of shape ({S}, {A}, d) or ({S}, d) in {kind}, "
                             f"got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"Expected finite features in {kind}")
        return arr.astype(float)
    raise ValueError(f"Expected features among {', '.join(FEATURE_SETS)} or a .npy file, "
                     f"got {kind!r}")


def load_feature_file(path: str | Path) -> np.ndarray:
    """A numeric array from a ``.npy`` file (``numpy.save``; never unpickled).

    Raises FileNotFoundError for a missing file and ValueError naming the file for anything
    but one real-valued array: an ``.npz`` archive (even when named ``.npy``), a pickled
    object array, text, strings, or complex numbers (whose imaginary parts would be lost).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Expected a features file (.npy), got {str(path)!r} "
                                f"({'a folder' if path.is_dir() else 'no such file'})")
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as exc:  # pickled data, or not a .npy file at all
        raise ValueError(f"Expected a numeric array saved with numpy.save in {path}, got a "
                         f"file numpy cannot read without unpickling ({exc})") from None
    except (OSError, EOFError) as exc:
        raise ValueError(f"Expected a numeric array saved with numpy.save in {path}, got an "
                         f"unreadable file ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an NpzFile: np.load reads archives by content
        names = list(getattr(arr, "files", []))
        close = getattr(arr, "close", None)
        if callable(close):
            close()
        raise ValueError(f"Expected one array (a .npy file written by numpy.save) in {path}, "
                         f"got an .npz archive of {len(names)} array(s) {names[:5]}; save "
                         f"the feature array alone with numpy.save")
    if arr.dtype.kind == "c":
        raise ValueError(f"Expected real-valued features in {path}, got complex numbers "
                         f"(dtype {arr.dtype}); pass the real part explicitly if that is meant")
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"Expected numeric features in {path}, got dtype {arr.dtype} "
                         f"({'strings' if arr.dtype.kind in 'US' else 'not numbers'})")
    return arr


def _product_features(phi: np.ndarray, product: Any) -> np.ndarray:
    """MDP features replicated per automaton state: ``(S_p, A, d * n_q)``, column
    ``q * d + i`` is feature ``i`` in the product states with automaton state ``q`` (module
    docstring, "Product features")."""
    q = np.asarray(product.automaton_state)
    nq = int(q.max()) + 1
    base = phi[np.asarray(product.mdp_state)]                     # (S_p, A, d)
    out = np.zeros(base.shape[:2] + (base.shape[2] * nq,))
    d = base.shape[2]
    for k in range(nq):
        sel = q == k
        out[sel, :, k * d:(k + 1) * d] = base[sel]
    return out


def _product_feature_blocks(product: Any, d: int) -> list[dict[str, Any]]:
    """The column blocks of :func:`_product_features` (for ``clusters.json``)."""
    q = np.asarray(product.automaton_state)
    aut = product.automaton
    rejecting = aut.rejecting_sinks()
    return [{"automaton_state": k, "columns": [k * d, (k + 1) * d],
             "accepting": bool(aut.is_accepting(k)), "rejecting": bool(k in rejecting),
             "product_states": int(np.sum(q == k))} for k in range(int(q.max()) + 1)]


def _cluster_chain(config: dict[str, Any]) -> Any:
    """One non-parametric BCIRL chain: a pure function of its config (a sweep job)."""
    from ltlrl import irl

    return irl.nonparametric_bcirl(config["model"], config["features"], config["demos"],
                                   gamma=config["gamma"], alpha=config["alpha"],
                                   seed=config["seed"], proposal=config["proposal"],
                                   progress=config["progress"])


def cluster_demonstrations(demos_path: str | Path, map_source: str | Path, *,
                           spec: str | None = None, features: str = "actions",
                           alpha: float = 3.0, gamma: float = 0.9, semantics: str = "finite",
                           backend: str = "auto", slip: float = 0.1, seed: int | None = 0,
                           out: str | Path | None = None, restarts: int = 1,
                           executor: Any = None, proposal: str = "split-merge",
                           progress: bool = True) -> ClusterReport:
    """Cluster the demonstrations of a JSON Lines file on the grid world of a map.

    Args:
        demos_path: JSON Lines file of trajectories over the map's states.
        map_source: ASCII map file (or a built-in map name, as ``ltlrl plan``).
        spec: optional LTL task; the clustering then runs on the product MDP, with the
            features replicated per automaton state (module docstring, "Product features").
        features: a feature-set name or a ``.npy`` file (module docstring).
        alpha: CRP concentration (thesis: 3).
        gamma: discount factor in ``(0, 1)`` (thesis: 0.9; 1 is refused up front: the grid
            has no terminal states, so soft value iteration would not converge).
        semantics: reading of ``spec`` (``"finite"``: LTLf over the episode; ``"infinite"``).
        backend: LTL translation backend (``"auto"``, ``"spot"``, ``"builtin"``).
        slip: the grid's slip probability.
        seed: random seed.
        out: output folder (nothing written when ``None``; checked before any work, files
            written atomically).
        restarts: independent Gibbs/EM chains (seeds from :func:`~ltlrl.experiments.sweep.
            job_seeds`); the one with the highest log-likelihood is kept (with ``restarts=1``
            the single chain uses ``seed`` itself).
        executor: where the chains run (see :func:`ltlrl.experiments.sweep.resolve_executor`;
            default: a local process pool when ``restarts > 1``).
        proposal: how a new cluster is opened (:func:`ltlrl.irl.nonparametric_bcirl`):
            ``"prior"`` (Algorithm 4 as printed) or ``"split-merge"`` (data-driven moves;
            the default, as in ``ltlrl cluster``).
    """
    from ltlrl.irl._common import check_gamma

    if out is not None:  # before any work, not after the clustering
        from ltlrl.experiments.files import check_output_folder

        out = check_output_folder(out)
    # gamma = 1 would pass as a discount, then soft value iteration would diverge on the grid
    # (it has no terminal states) and fail after minutes: refuse it here
    gamma = check_gamma(gamma, allow_one=False)
    if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 1:
        raise ValueError(f"Expected restarts >= 1, got {restarts!r}")
    problem = _clustering_problem(demos_path, map_source, spec=spec, features=features,
                                  semantics=semantics, backend=backend, slip=slip)
    res = _best_chain(problem, gamma=gamma, alpha=alpha, seed=seed, proposal=proposal,
                      progress=progress, restarts=restarts, executor=executor)
    labels = np.asarray(res.labels)
    K = res.thetas.shape[0]
    sizes = [int(np.sum(labels == j)) for j in range(K)]
    files: list[Path] = []
    if out is not None:
        settings = {"demonstrations": str(demos_path), "map": str(map_source), "spec": spec,
                    "semantics": semantics if problem.product is not None else None,
                    "features": features, "alpha": alpha, "gamma": gamma, "seed": seed,
                    "restarts": restarts, "proposal": proposal}
        files = _write_clustering(Path(out), res, problem, settings, sizes)
    return ClusterReport(n_clusters=int(K), sizes=sizes, labels=labels.tolist(),
                         log_likelihood=float(res.log_likelihood),
                         on_product=problem.product is not None, files=files)


@dataclass(frozen=True, eq=False)
class _Problem:
    """What the clustering runs on: ``model`` (the grid's MDP, or its product with the task),
    ``features`` ``(S, A, d)`` over it, the demonstrations over its states, the number
    ``d_mdp`` of MDP features, and the ``product`` (``None`` without a task)."""

    model: Any
    features: np.ndarray
    demos: list
    d_mdp: int
    product: Any = None


def _clustering_problem(demos_path: str | Path, map_source: str | Path, *, spec: str | None,
                        features: str, semantics: str, backend: str, slip: float) -> _Problem:
    """Load the demonstrations and the map, build the features, and with ``spec`` move all
    three to the product MDP (features replicated per automaton state)."""
    from ltlrl import irl
    from ltlrl.envs import GridWorld
    from ltlrl.experiments.planning import load_map

    demos = irl.load_demonstrations(demos_path)
    grid = GridWorld.from_ascii(load_map(map_source), slip=slip)
    mdp = grid.to_mdp()
    phi = grid_features(mdp, features)
    d_mdp = int(phi.shape[2])
    if spec is None:
        return _Problem(model=mdp, features=phi, demos=demos, d_mdp=d_mdp)
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    product = compose(mdp, translate(spec, semantics=semantics, backend=backend))
    return _Problem(model=product, features=_product_features(phi, product),
                    demos=irl.lift(demos, product), d_mdp=d_mdp, product=product)


def _best_chain(problem: _Problem, *, gamma: float, alpha: float, seed: int | None,
                proposal: str, progress: bool, restarts: int, executor: Any) -> Any:
    """One chain with ``seed`` itself (``restarts=1``), or the most likely of ``restarts``
    chains with seeds from :func:`~ltlrl.experiments.sweep.job_seeds` run by a sweep."""
    base = {"model": problem.model, "features": problem.features, "demos": problem.demos,
            "gamma": gamma, "alpha": alpha, "proposal": proposal, "progress": progress}
    if restarts == 1:
        return _cluster_chain({**base, "seed": seed})
    from ltlrl.experiments.sweep import job_seeds, sweep

    # each chain shows its per-sweep bar too: with many demonstrations a chain takes
    # minutes, and the bar over finished chains alone would stand still meanwhile
    configs = [{**base, "seed": chain_seed} for chain_seed in job_seeds(seed, restarts)]
    chains = sweep(_cluster_chain, configs, executor=executor, progress=progress,
                   raise_on_error=True, desc="cluster chains")
    return max(chains, key=lambda r: float(r.log_likelihood))


def _write_clustering(out: Path, res: Any, problem: _Problem, settings: dict[str, Any],
                      sizes: list[int]) -> list[Path]:
    """``clusters.json``, ``rewards.npz``, ``policies.npz`` and ``responsibilities.png`` in
    ``out`` (each written atomically); returns their paths."""
    from ltlrl.experiments.files import atomic_path, write_text_atomic
    from ltlrl.experiments.plots import plot_responsibilities

    out.mkdir(parents=True, exist_ok=True)
    model, labels, K = problem.model, np.asarray(res.labels), res.thetas.shape[0]
    on_product = problem.product is not None
    data = {
        **settings,
        "on_product": on_product,
        "product_feature_blocks": _product_feature_blocks(problem.product, problem.d_mdp)
        if on_product else None,
        "n_states": int(model.n_states), "n_actions": int(model.n_actions),
        "n_clusters": int(K), "sizes": sizes, "labels": labels.tolist(),
        "responsibilities": np.asarray(res.responsibilities).round(6).tolist(),
        "weights": np.asarray(res.weights).tolist(),
        "thetas": np.asarray(res.thetas).tolist(),
        "log_likelihood": float(res.log_likelihood),
        "history": {k: [float(x) for x in v] for k, v in res.history.items()},
    }
    files = [write_text_atomic(out / "clusters.json", json.dumps(data, indent=1))]
    rewards = np.einsum("sad,kd->ksa", problem.features, np.asarray(res.thetas))
    with atomic_path(out / "rewards.npz") as tmp:
        np.savez_compressed(tmp, rewards=rewards, thetas=np.asarray(res.thetas))
    with atomic_path(out / "policies.npz") as tmp:
        np.savez_compressed(tmp, policies=np.asarray(res.policies))
    files += [out / "rewards.npz", out / "policies.npz"]
    with atomic_path(out / "responsibilities.png") as tmp:
        plot_responsibilities(np.asarray(res.responsibilities), tmp,
                              title=f"non-parametric BCIRL: {K} clusters, sizes {sizes}")
    files.append(out / "responsibilities.png")
    return files
