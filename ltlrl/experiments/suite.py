"""A generated suite of grid-world tasks for choosing and checking learner defaults.

An instance is drawn from one integer ``seed``: a map family and size, a slip probability, a
task family and its number of regions, then the map (:mod:`ltlrl.envs.families`) and the task
string. Every instance carries its exact ``pmax`` (finite semantics, LTLf over the episode:
the thesis's reading of an episodic task) from :func:`ltlrl.product.max_satisfaction`.
Instances whose ``pmax`` is below ``min_pmax`` (a task nobody can do reliably) are redrawn
from the next sub-seed, so a seed always gives the same instance.

Task families (:data:`TASK_FAMILIES`; ``k`` regions ``a, b, ...``, avoid ``o`` and, with
hazards, ``h``):

``sequence``      ``F(a & F(b & F c)) & G !o``            (visit in order)
``conjunction``   ``F a & F b & F c & G !o``              (visit in any order)
``disjunction``   ``(F(a & F c) | F(b & F c)) & G !o``    (``a`` or ``b``, then ``k - 1`` more regions
                  in order; the chapter-4 shape for ``k = 2``)
``until``         ``(!b U a) & F b & G !o``               (``a`` before ``b``; ``k = 3`` adds ``F c``)
``avoid``         a sequence with a second avoid atom: ``F(a & F b) & G !o & G !h``

Seeds: :data:`TUNE_SEEDS` are the instances defaults may be chosen on, :data:`HELD_OUT_SEEDS`
the ones results are reported on (never tuned on).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["TASK_FAMILIES", "MAP_SIZES", "SLIPS", "TUNE_SEEDS", "HELD_OUT_SEEDS",
           "SuiteInstance", "task_spec", "make_instance", "make_suite"]

TASK_FAMILIES = ("sequence", "conjunction", "disjunction", "until", "avoid")
#: Map side lengths drawn by :func:`make_instance` (``max_size`` caps them).
MAP_SIZES = (10, 12, 15, 20, 25, 30, 40)
SLIPS = (0.0, 0.05, 0.1, 0.15, 0.2)
#: Seeds of the tuning instances and of the held-out instances.
TUNE_SEEDS = range(0, 40)
HELD_OUT_SEEDS = range(1000, 1040)

_REGIONS = ("a", "b", "c", "d", "e", "f")


def task_spec(family: str, k: int) -> str:
    """The task string of ``family`` over ``k`` regions (see the module docstring)."""
    if family not in TASK_FAMILIES:
        raise ValueError(f"Expected a task family among {TASK_FAMILIES}, got {family!r}")
    if not 2 <= k <= 4:
        raise ValueError(f"Expected 2 to 4 regions, got {k}")
    r = _REGIONS[:k]
    if family == "sequence" or family == "avoid":
        return _sequence(r) + " & G !o" + (" & G !h" if family == "avoid" else "")
    if family == "conjunction":
        return " & ".join(f"F {a}" for a in r) + " & G !o"
    if family == "disjunction":
        # two alternative first regions, then k - 1 more in order
        first, second, rest = r[0], r[1], _REGIONS[2:k + 1]
        tail = _sequence(rest)
        return f"(F({first} & {tail}) | F({second} & {tail})) & G !o"
    # until: a before b, then the remaining regions in any order
    extra = "".join(f" & F {a}" for a in r[2:])
    return f"(!{r[1]} U {r[0]}) & F {r[1]}{extra} & G !o"


def _sequence(atoms: Sequence[str]) -> str:
    """``F(a1 & F(a2 & ... F an))``."""
    out = f"F {atoms[-1]}"
    for atom in reversed(atoms[:-1]):
        out = f"F({atom} & {out})"
    return out


def _regions_needed(family: str, k: int) -> int:
    return k + 1 if family == "disjunction" else k


@dataclass(frozen=True, eq=False)
class SuiteInstance:
    """One generated (map, task) pair.

    Attributes:
        name: ``"<family>-<W>x<H>-<task>-s<seed>"``; seed: the instance seed.
        family, width, height, slip, options: the map generator's arguments.
        task_family, k, spec: the task family, its number of regions and the LTL string.
        grid: the :class:`~ltlrl.envs.GridWorld`; pmax: exact maximal probability (finite
            semantics, unbounded number of steps).
        distance: steps of the shortest route to acceptance in the product graph that never
            enters a violating state (the deterministic relaxation), from the start.
    """

    name: str
    seed: int
    family: str
    width: int
    height: int
    slip: float
    task_family: str
    k: int
    spec: str
    grid: Any
    pmax: float
    distance: float
    options: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (the map as ASCII)."""
        return {"name": self.name, "seed": self.seed, "family": self.family,
                "width": self.width, "height": self.height, "slip": self.slip,
                "task_family": self.task_family, "k": self.k, "spec": self.spec,
                "pmax": self.pmax, "distance": self.distance, "options": self.options,
                "map": self.grid.to_ascii()}


def _draw(rng: np.random.Generator, max_size: int, min_size: int) -> dict[str, Any]:
    sizes = [s for s in MAP_SIZES if min_size <= s <= max_size]
    if not sizes:
        raise ValueError(f"Expected a size range meeting {MAP_SIZES}, got {min_size}..{max_size}")
    family = str(rng.choice(["open", "maze", "rooms", "detour"]))
    size = int(rng.choice(sizes))
    width, height = size, size
    if family == "detour" and rng.random() < 0.5:
        height = max(min_size, int(round(size * 2 / 3)))
    slip = float(rng.choice(SLIPS))
    task_family = str(rng.choice(TASK_FAMILIES))
    k = int(rng.integers(2, 5)) if task_family != "avoid" else int(rng.integers(2, 4))
    options: dict[str, Any] = {}
    if family == "open":
        options["density"] = float(rng.choice([0.05, 0.1, 0.15, 0.2]))
    elif family == "maze":
        options["walls"] = "wall" if size > 15 or rng.random() < 0.5 else "obstacle"
        options["loops"] = float(rng.choice([0.05, 0.15, 0.3]))
        if options["walls"] == "wall":
            options["obstacles"] = float(rng.choice([0.0, 0.03]))
    elif family == "rooms":
        options["rooms"] = int(rng.choice([2, 3])) if size >= 15 else 2
        options["walls"] = str(rng.choice(["wall", "obstacle"]))
        options["door"] = int(rng.choice([1, 2]))
        options["obstacles"] = float(rng.choice([0.0, 0.03]))
    else:
        options["density"] = float(rng.choice([0.0, 0.03, 0.06]))
    options["regions"] = _regions_needed(task_family, k)
    options["region_size"] = 1 if family == "maze" else int(rng.choice([1, 2]))
    if task_family == "avoid":
        options["hazards"] = max(2, size * size // 40)
    return {"family": family, "width": width, "height": height, "slip": slip,
            "task_family": task_family, "k": k, "options": options}


def make_instance(seed: int, *, max_size: int = 40, min_size: int = 10,
                  min_pmax: float = 0.2, attempts: int = 50) -> SuiteInstance:
    """The suite instance of ``seed`` (see the module docstring): map, task and exact pmax.

    Raises ``ValueError`` if no draw of ``attempts`` reaches ``min_pmax``.
    """
    from ltlrl.envs.families import generate_map
    from ltlrl.ltl import translate
    from ltlrl.product import compose, max_satisfaction
    from ltlrl.shaping import critic_init

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"Expected a non-negative integer seed, got {seed!r}")
    children = np.random.SeedSequence(int(seed)).spawn(attempts)
    for child in children:
        rng = np.random.default_rng(child)
        d = _draw(rng, max_size, min_size)
        try:
            grid = generate_map(d["family"], d["width"], d["height"], slip=d["slip"],
                                seed=rng, **d["options"])
        except ValueError:
            continue
        spec = task_spec(d["task_family"], d["k"])
        mdp = grid.to_mdp()
        missing = set(_atoms(spec)) - set(mdp.atoms)
        if missing:
            continue
        automaton = translate(spec, semantics="finite")
        pmax = float(max_satisfaction(mdp, automaton, semantics="finite").probability)
        if pmax < min_pmax:
            continue
        product = compose(mdp, automaton, violation="sink")
        v = critic_init(product, gamma=0.5, method="product")[int(product.initial)]
        dist = float(np.log(v) / np.log(0.5)) if v > 0 else float("inf")
        name = (f"{d['family']}-{d['width']}x{d['height']}-{d['task_family']}{d['k']}"
                f"-s{int(seed)}")
        return SuiteInstance(name=name, seed=int(seed), family=d["family"], width=d["width"],
                             height=d["height"], slip=d["slip"], task_family=d["task_family"],
                             k=d["k"], spec=spec, grid=grid, pmax=pmax, distance=round(dist),
                             options=d["options"])
    raise ValueError(f"Expected an instance with pmax >= {min_pmax} from seed {seed}, got none "
                     f"in {attempts} draws")


def _atoms(spec: str) -> Iterable[str]:
    from ltlrl.ltl import parse

    return parse(spec).atoms


def make_suite(seeds: Iterable[int], *, max_size: int = 40, min_size: int = 10,
               min_pmax: float = 0.2) -> list[SuiteInstance]:
    """The instances of ``seeds`` (see :func:`make_instance`)."""
    return [make_instance(int(s), max_size=max_size, min_size=min_size, min_pmax=min_pmax)
            for s in seeds]
