"""Sensing like a vehicle's: range, noise and latency between the simulation and the method.

:class:`Sensor` turns the true :class:`~controller.domain.state.Snapshot` of a step into
what the AV perceives (``sensing.*``): the surrounding vehicles as they were
``latency_s`` ago (whole steps; at the start, the oldest there is), only those within
``range_m`` of the AV's front bumper now, each position and speed with Gaussian noise drawn
from a generator seeded by the run's seed, so a seed still gives one run. The AV's own
state is its own (odometry, not sensing) and stays exact. With the defaults it returns the
snapshot itself.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from controller.config import SensingConfig
from controller.domain.state import Neighbour, Snapshot

SEED_STREAM = 15  # the sensor's random stream, apart from anything else seeded by the run's seed


class Sensor:
    def __init__(self, cfg: SensingConfig, *, step_s: float, seed: int) -> None:
        self.cfg = cfg
        self.lag_steps = int(round(cfg.latency_s / step_s))
        self.perfect = cfg.range_m is None and cfg.position_noise_m == 0.0 and cfg.speed_noise_mps == 0.0
        self.perfect = self.perfect and self.lag_steps == 0
        self._rng = np.random.default_rng([seed, SEED_STREAM])
        self._past: deque[tuple[Neighbour, ...]] = deque(maxlen=self.lag_steps + 1)

    def perceive(self, snap: Snapshot) -> Snapshot:
        """What the method sees of the step whose truth is ``snap``."""
        if self.perfect:
            return snap
        self._past.append(snap.neighbours)
        seen = [n for n in self._past[0] if self._in_range(snap, n)]
        seen = [self._noisy(n) for n in seen]
        by_id = {n.vid: n for n in seen}
        fv = by_id.get(snap.fv.vid) if snap.fv is not None else None
        rv = by_id.get(snap.rv.vid) if snap.rv is not None else None
        return dataclasses.replace(snap, fv=fv, rv=rv, neighbours=tuple(seen))

    def _in_range(self, snap: Snapshot, n: Neighbour) -> bool:
        r = self.cfg.range_m
        return r is None or math.hypot(n.state.x_m - snap.av.x_m, n.state.y_m - snap.av.y_m) <= r

    def _noisy(self, n: Neighbour) -> Neighbour:
        c = self.cfg
        if c.position_noise_m == 0.0 and c.speed_noise_mps == 0.0:
            return n
        dx, dy, dv = self._rng.normal(0.0, 1.0, 3) * (c.position_noise_m, c.position_noise_m, c.speed_noise_mps)
        st = n.state
        noisy = dataclasses.replace(
            st, x_m=st.x_m + float(dx), y_m=st.y_m + float(dy), speed_mps=max(0.0, st.speed_mps + float(dv))
        )
        return dataclasses.replace(n, state=noisy)
