"""Encoders (integer counts, velocity from counts) and sensor noise, seeded for determinism."""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


class Encoders:
    """Incremental encoders on several shafts.

    Channel k reads the joint angle q of the shaft it sits on (a motor shaft turns r q; a link
    encoder, r = 1, turns q) as counts = floor(counts_per_rev * r q / 2 pi) (CHECKLIST
    section 3) and reports the joint angle counts * 2 pi / (counts_per_rev * r): always a
    multiple of 2 pi / (counts_per_rev * r). Velocity is the count difference over the time
    since the last read, optionally low-passed.
    """

    def __init__(self, counts_per_rev: np.ndarray, gear_ratio: np.ndarray, period: float,
                 cutoff_hz: float = 0.0, noise_counts: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        self.counts_per_rev = np.asarray(counts_per_rev, dtype=float)
        # counts per radian of the joint: r counts_per_rev / 2 pi (one product a read)
        self._counts_per_radian = self.counts_per_rev * np.asarray(gear_ratio, float) / TWO_PI
        self.radians_per_count = TWO_PI / (self.counts_per_rev * np.asarray(gear_ratio, float))
        self.period = period
        self.smoothing = 1.0 - np.exp(-TWO_PI * cutoff_hz * period) if cutoff_hz > 0 else 1.0
        self.noise_counts = noise_counts
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._last_counts = np.zeros_like(self.counts_per_rev)
        self._last_time = 0.0
        self._velocity = np.zeros_like(self.counts_per_rev)
        self._scale_elapsed, self._scale = 0.0, self.radians_per_count  # per count per second

    def counts(self, angle: np.ndarray) -> np.ndarray:
        """Integer counts (as floats) for the true joint angles, with jitter if configured."""
        counts = np.floor(angle * self._counts_per_radian)
        if self.noise_counts > 0.0:
            counts += np.round(self.rng.normal(0.0, self.noise_counts, counts.shape))
        return counts

    def reset(self, angle: np.ndarray, time: float = 0.0) -> None:
        """Start from rest at these joint angles."""
        self._last_counts = self.counts(angle)
        self._last_time = time
        self._velocity = np.zeros_like(self._velocity)

    def read(self, angle: np.ndarray, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Measured joint angles of the true ones, and velocities from the counts since the
        previous read."""
        counts = self.counts(angle)
        elapsed = time - self._last_time
        if elapsed > 0.0:
            if elapsed != self._scale_elapsed:  # the same period, as a rule: divided once
                self._scale_elapsed = elapsed
                self._scale = self.radians_per_count / elapsed
            raw = (counts - self._last_counts) * self._scale
            if self.smoothing == 1.0:
                self._velocity = raw
            else:
                self._velocity = self._velocity + self.smoothing * (raw - self._velocity)
            self._last_counts = counts
            self._last_time = time
        return counts * self.radians_per_count, self._velocity
