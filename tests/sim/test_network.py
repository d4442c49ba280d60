"""The virtual network's receivers (issue 17): kept per sender between ENRA's moves, they are
exactly those a test of every camera at every message finds, in the same order, also after
moves and for distances at the range itself."""

import numpy as np
import pytest

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import HEARTBEAT, SYNC
from acn_mw.sim.network import VirtualNetwork


def every_camera_in_range(centers: np.ndarray, sender: int, reach: float) -> list[int]:
    d2 = (centers[:, 0] - centers[sender, 0]) ** 2 + (centers[:, 1] - centers[sender, 1]) ** 2
    return [int(j) for j in np.flatnonzero(d2 <= reach * reach) if j != sender]


def network(grid: int, area: float, centers: np.ndarray, seed: int = 0, **kw) -> VirtualNetwork:
    return VirtualNetwork(ScenarioConfig(grid=grid, area_m=area, **kw), centers, np.random.default_rng(seed))


@pytest.mark.parametrize("grid", [3, 10, 32])
def test_the_kept_receivers_are_those_a_scan_of_every_camera_finds_after_any_move(grid):
    rng = np.random.default_rng(grid)
    area = 25.0 * grid
    centers = rng.uniform(-0.1 * area, 1.1 * area, (grid * grid, 2))
    net = network(grid, area, centers)
    # Cameras at the range (up to rounding), straight and diagonal, from camera 0.
    net.move(1, centers[0, 0] + net.range, centers[0, 1])
    net.move(2, centers[0, 0] - net.range * 0.6, centers[0, 1] + net.range * 0.8)
    for step in range(300):
        if step % 3 == 0:  # ENRA moves a center, often far
            node = int(rng.integers(3, grid * grid))
            net.move(node, *rng.uniform(-0.1 * area, 1.1 * area, 2))
        sender = int(rng.integers(0, grid * grid)) if step else 0
        assert net._in_range(sender).tolist() == every_camera_in_range(net.centers, sender, net.range)


def test_broadcast_delivers_to_the_neighbours_with_a_latency_each_and_counts_losses():
    grid, area = 4, 100.0
    centers = np.array([(12.5 + 25 * i, 12.5 + 25 * j) for j in range(grid) for i in range(grid)])
    lossless, lossy = network(grid, area, centers), network(grid, area, centers, loss_c2c=0.5)
    got = lossless.broadcast(5, HEARTBEAT)
    assert [j for j, _ in got] == every_camera_in_range(centers, 5, lossless.range)
    assert all(0.002 <= latency <= 0.02 for _, latency in got)
    for _ in range(200):
        lossy.broadcast(5, HEARTBEAT)
    assert lossy.sent == 200 and lossy.delivered + lossy.dropped_c2c == 200 * len(got)
    assert 0.4 < lossy.dropped_c2c / (200 * len(got)) < 0.6
    lossless.listen_sync(3, frozenset({5}))
    assert [j for j, _ in lossless.broadcast(5, SYNC)] == [3]


@pytest.mark.parametrize("loss", [0.0, 0.4])
def test_kept_requests_are_those_of_a_draw_per_request_in_order(loss):
    centers = np.array([[0.0, 0.0], [25.0, 0.0]])
    net = network(2, 50.0, centers, seed=5, loss_perceiver=loss)
    reference = np.random.default_rng(5)
    payloads = [bytes([k]) * 30 for k in range(40)]
    kept_total = 0
    for _ in range(5):
        kept = net.kept_requests(payloads)
        mask = reference.random(len(payloads)) >= loss if loss > 0 else np.ones(len(payloads), dtype=bool)
        assert kept == [data for data, keep in zip(payloads, mask.tolist()) if keep]
        kept_total += len(kept)
    assert net.requests_delivered == kept_total and net.dropped_perceiver == 5 * len(payloads) - kept_total
    assert (loss == 0) == (kept_total == 5 * len(payloads))
