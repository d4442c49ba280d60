"""The random streams of a simulated world, one home for both runners of it.

``acn sim`` and ``acn world`` draw the same targets and the same perceiver noise for a seed,
so the live network and the simulator can be compared run for run (DESIGN.md §8). Each
stream is an independent ``numpy`` generator spawned from the scenario's seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Streams:
    targets: np.random.Generator  # arrivals, entry points, paths, salience (sim/targets.py)
    perceivers: np.random.Generator  # localization error (sim/perceivers.py)
    network: np.random.Generator  # latency and loss of the simulator's virtual network
    phase: np.random.Generator  # the cameras' start phases in the simulator
    clocks: np.random.Generator  # the cameras' clock offsets and drifts, and their views (sim/views.py)
    relay: np.random.Generator  # loss and latency of the observed TIMs the perceivers hear (sim/perceivers.py)


def streams(seed: int) -> Streams:
    """The streams of ``seed``; adding one at the end leaves the others as they were."""
    return Streams(*(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)))
