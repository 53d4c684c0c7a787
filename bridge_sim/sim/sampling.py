"""Sampling the FD state's modal coordinates, and their amplitudes (envelopes).

One definition of amplitude: the sliding one-period first-harmonic (lock-in) amplitude
of each modal coordinate (``physics.model.envelope.LockInEnvelope``), sampled every
``stride`` integrator steps (``LOCKIN_SAMPLES_PER_PERIOD`` a period of the tracked mode);
a mode too fast for that sampling, and every mode until one period has been sampled,
keeps the instantaneous envelope sqrt(q^2 + (q'/omega)^2).

``ModalSampler.run`` advances the FD model, sampling as it goes, and folds the samples
into the lock-ins before it returns; ``envelopes`` only reads. Only the last lock-in
window of a long advance is sampled: its first part runs in one kernel call, so sampling
costs at most one window of short calls per advance, whatever the real-time factor.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bridge_sim.physics.model.envelope import LockInEnvelope, ModalProjector

#: the modal coordinates are sampled at least this often per period of the tracked mode,
#: for the lock-in amplitude estimate (not the settling rule's sampling:
#: analysis.settling.SETTLING_SAMPLES_PER_PERIOD)
LOCKIN_SAMPLES_PER_PERIOD = 64


class ModalSampler:
    """Lock-in amplitudes of the ``projector``'s modes, sampled every ``stride`` steps of
    ``dt`` (dimensionless FD time); ``period_mode_omega`` sets the stride."""

    def __init__(self, projector: ModalProjector, dt: float, period_mode_omega: float):
        self.projector = projector
        per_period = 2 * math.pi / (period_mode_omega * dt)
        self.stride = max(1, int(per_period // LOCKIN_SAMPLES_PER_PERIOD))
        self._lockins: list[LockInEnvelope | None] = []
        for w in projector.omega:
            try:
                self._lockins.append(LockInEnvelope(w, self.stride * dt))
            except ValueError:  # too fast for the sampling: the instantaneous envelope
                self._lockins.append(None)
        windows = [lk.window for lk in self._lockins if lk is not None] or [1]
        self._keep = max(windows)
        self._samples = np.zeros((len(self._lockins), 2 * self._keep))
        self._n = 0
        self._to_sample = 0
        # the lock-ins' values and which of them hold a whole window, as arrays (they
        # change only in fold and reset): envelopes then needs no Python loop
        self._ready = np.zeros(len(self._lockins), dtype=bool)
        self._values = np.full(len(self._lockins), np.nan)
        self._all_ready = False

    def reset(self) -> None:
        """Forget every sample (a new initial condition)."""
        for lock in self._lockins:
            if lock is not None:
                lock.reset()
        self._n = 0
        self._to_sample = 0
        self._lockins_changed()

    def _lockins_changed(self) -> None:
        for k, lock in enumerate(self._lockins):
            self._ready[k] = lock is not None and lock.ready
            self._values[k] = math.nan if lock is None else lock.value
        self._all_ready = bool(self._ready.all())

    def sample(self, x: np.ndarray) -> None:
        """Store the modal coordinates of state ``x`` now (cheap; folded by ``fold``)."""
        if self._n == self._samples.shape[1]:  # keep only what a window needs
            self._samples[:, :self._keep] = self._samples[:, -self._keep:]
            self._n = self._keep
        q, _ = self.projector.coordinates(x)
        self._samples[:, self._n] = q
        self._n += 1

    def fold(self) -> None:
        """Feed the stored samples to the lock-ins."""
        if self._n:
            block = self._samples[:, :self._n]
            for k, lock in enumerate(self._lockins):
                if lock is not None:
                    lock.update(block[k])
            self._n = 0
            self._lockins_changed()

    def run(self, n: int, advance: Callable[[int], None],
            state: Callable[[], np.ndarray]) -> None:
        """Advance ``n`` steps by ``advance(k)``, sampling ``state()`` every ``stride``
        steps over the last lock-in window, then fold (also when ``advance`` raises)."""
        left = n
        tail = (self._keep + 1) * self.stride
        try:
            if left > 2 * tail:
                bulk = left - tail
                advance(bulk)
                left -= bulk
                self.reset()
            while left > 0:
                k = min(left, self._to_sample or self.stride)
                advance(k)
                left -= k
                self._to_sample = (self._to_sample or self.stride) - k
                if self._to_sample == 0:
                    self.sample(state())
        finally:
            self.fold()

    def envelopes(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Amplitude of every projected mode (span fractions) at state (x, v): the lock-in
        estimate once one period has been sampled, else the instantaneous envelope.
        Reads only."""
        if self._all_ready:  # (the usual case after one period: no projection needed)
            return self._values.copy()
        return np.where(self._ready, self._values, self.projector.amplitudes(x, v))
