"""Synthetic lateral-rate signals with a known decay, shared by the estimation tests.

A module of its own (not conftest): tests/nodes has a conftest too, and pytest
imports both as the top-level module ``conftest`` when the two directories run
together, so ``from conftest import ...`` would find the wrong one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A representative case: spin 11.3 rad/s, sigma = 1.2 -> Omega ~ 2.3 rad/s, t_hat ~ 5.8 s.
ALPHA = -0.4  # [1/s]
OMEGA = 2.3  # [rad/s]
AMPLITUDE = 0.05  # [rad/s]
RATE = 100.0  # [Hz]


@dataclass(frozen=True)
class Signal:
    t: np.ndarray
    q: np.ndarray
    r: np.ndarray
    noise_std: float  # per axis [rad/s]

    @property
    def noise_var(self) -> float:
        """Complex noise variance E|w|^2 = 2 s_g^2."""
        return 2.0 * self.noise_std**2


def make_signal(
    rng: np.random.Generator,
    *,
    snr_db: float = 20.0,
    duration: float = 5.0,
    rate: float = RATE,
    alpha: float = ALPHA,
    omega: float = OMEGA,
    amplitude: float = AMPLITUDE,
    t: np.ndarray | None = None,
) -> Signal:
    """b exp((alpha + i omega) t) + complex white noise; SNR = A^2 / E|w|^2 per sample."""
    if t is None:
        t = np.arange(round(duration * rate)) / rate
    noise_var = amplitude**2 / 10.0 ** (snr_db / 10.0)
    sg = math.sqrt(noise_var / 2.0)
    phase = rng.uniform(0.0, 2.0 * math.pi)
    z = amplitude * np.exp(1j * phase + (alpha + 1j * omega) * (t - t[0]))
    q = z.real + sg * rng.standard_normal(t.size)
    r = z.imag + sg * rng.standard_normal(t.size)
    return Signal(t=t, q=q, r=r, noise_std=sg)
