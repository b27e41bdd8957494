"""Case expansion: the product × list × Monte Carlo samples of a campaign, each with its content
hash and seed.

The cases are, in this order, every combination of ``cases.product`` (first key slowest), each
merged with every entry of ``cases.list`` (the entry's values win), each with every sample
i = 0 … n−1 of ``cases.monte_carlo`` (its ``scatter`` drawn from
``numpy.random.default_rng([seed, i])``, the draws in the order of the names, and the sample's
index as parameter ``sample``). A case's **seed** is its ``seed`` parameter or, without one, the
first 63 bits of SHA-256 of its parameters; its **hash** is SHA-256 of everything its result
depends on (the config file's text, compute, settings, pulse, parameters and seed,
:data:`CASE_FORMAT`). Neither depends on where or when the case runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .spec import Campaign

__all__ = ["CASE_FORMAT", "Case", "count", "expand"]

CASE_FORMAT = 1  # raised when a runner's results for the same inputs change


@dataclass(frozen=True)
class Case:
    index: int
    params: dict  # name -> value, "@seed" resolved, incl. "seed"
    seed: int
    hash: str


def _canonical(x) -> str:
    return json.dumps(x, sort_keys=True, separators=(",", ":"), allow_nan=False)


def seed_of(params: dict) -> int:
    """The seed of a case without a ``seed`` parameter: from its parameters alone."""
    if "seed" in params:
        return int(params["seed"])
    digest = hashlib.sha256(_canonical(params).encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def count(c: Campaign) -> int:
    n = 1
    for v in c.product.values():
        n *= len(v)
    return n * max(1, len(c.cases)) * (c.monte_carlo["n"] if c.monte_carlo else 1)


def _draws(mc: dict, i: int) -> dict:
    rng = np.random.default_rng([mc["seed"], i])
    out = {}
    for name in sorted(mc["scatter"]):
        dist, a, b = mc["scatter"][name]
        out[name] = float(rng.normal(a, b) if dist == "normal" else rng.uniform(a, b))
    return out


def expand(c: Campaign) -> Iterator[Case]:
    """The campaign's cases, in order (a generator: 1e5 cases need not sit in a list)."""
    keys = list(c.product)
    listed = c.cases or [{}]
    samples = range(c.monte_carlo["n"]) if c.monte_carlo else [None]
    head = {"format": CASE_FORMAT, "config": c.config_digest, "compute": c.compute,
            "settings": c.settings, "pulse": c.pulse}  # fmt: skip
    index = 0
    for combo in itertools.product(*(c.product[k] for k in keys)):
        for entry in listed:
            for i in samples:
                p = {**dict(zip(keys, combo, strict=True)), **entry}
                if i is not None:
                    p["sample"] = i
                    p.update(_draws(c.monte_carlo, i))
                seed = seed_of({k: v for k, v in p.items() if k != "seed"} if "seed" not in p
                               else p)  # fmt: skip
                p = {k: (seed if v == "@seed" else v) for k, v in p.items()}
                p["seed"] = seed
                digest = hashlib.sha256(_canonical({**head, "params": p}).encode()).hexdigest()
                yield Case(index, p, seed, digest[:20])
                index += 1
