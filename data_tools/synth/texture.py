"""Procedural solid colour textures: each body part gets its own, fixed in its reference frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SolidTexture:
    """A sum of random 3D sinusoids per colour channel around a base colour.

    Attributes:
        frequencies: ``(K, 3)`` angular spatial frequencies, radians per metre.
        phases: ``(K,)`` radians.
        amplitudes: ``(K, 3)`` contribution of each sinusoid to R, G, B.
        base: ``(3,)`` mean albedo in [0, 1].
    """

    frequencies: np.ndarray
    phases: np.ndarray
    amplitudes: np.ndarray
    base: np.ndarray

    def albedo(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3) float64`` albedo in [0.03, 1] at reference-frame points ``(N, 3)`` (metres)."""
        waves = np.sin(points @ self.frequencies.T + self.phases)
        return np.clip(self.base + waves @ self.amplitudes, 0.03, 1.0)


def random_texture(
    rng: np.random.Generator,
    n_waves: int = 40,
    wavelengths: tuple[float, float] = (0.025, 0.2),
) -> SolidTexture:
    """A rich, non-repeating texture with wavelengths log-uniform in ``wavelengths`` (metres).

    The shortest wavelength should span several pixels of the cameras that film it, or the
    images alias and photo-consistency suffers for reasons unrelated to the geometry.
    """
    directions = rng.normal(size=(n_waves, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    lam = np.exp(rng.uniform(np.log(wavelengths[0]), np.log(wavelengths[1]), n_waves))
    frequencies = directions * (2 * np.pi / lam)[:, None]
    amplitudes = rng.normal(scale=0.5 / np.sqrt(n_waves), size=(n_waves, 3))
    amplitudes += rng.normal(scale=0.5 / np.sqrt(n_waves), size=(n_waves, 1))  # luminance
    base = rng.uniform(0.3, 0.7, size=3)
    return SolidTexture(frequencies, rng.uniform(0, 2 * np.pi, n_waves), amplitudes, base)
