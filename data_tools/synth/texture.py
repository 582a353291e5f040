"""Procedural solid colour textures: each body part gets its own, fixed in its reference frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.skeleton import Skeleton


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


_SKIN = np.array([0.88, 0.68, 0.55])
_HAIR = np.array([0.16, 0.11, 0.08])
_EYES = np.array([0.06, 0.05, 0.05])
_LIPS = np.array([0.47, 0.16, 0.16])
_EYE = (0.35, 0.15, 0.12)  # half the eyes' spacing, their height and radius, head radii
_MOUTH = (0.0, -0.45, 0.3, 0.08)  # centre x, y and half width, half height, head radii


@dataclass(frozen=True)
class FaceTexture:
    """A head: skin with two eyes and a mouth on the side facing ``forward``, hair elsewhere,
    with the part's own :class:`SolidTexture` (``detail``) laid over both at half contrast (the
    head stays textured for photo-consistency). Person detectors find people by their face
    (MediaPipe Pose finds none on a capsule body without one, docs/skeleton.md).

    Attributes:
        detail: the head's texture.
        centre: ``(3,)`` the face's centre behind the skin (the head joint), reference metres.
        forward, up: ``(3,)`` unit directions the face looks and its top, reference frame.
        radius: the head's radius, metres.
    """

    detail: SolidTexture
    centre: np.ndarray
    forward: np.ndarray
    up: np.ndarray
    radius: float

    def albedo(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3) float64`` albedo in [0.03, 1] at reference-frame points ``(N, 3)``."""
        v = (points - self.centre) / self.radius
        x, y = v @ np.cross(self.up, self.forward), v @ self.up
        front = v @ self.forward > 0
        colour = np.where(front[:, None], _SKIN, _HAIR)
        eyes = (np.abs(x) - _EYE[0]) ** 2 + (y - _EYE[1]) ** 2 < _EYE[2] ** 2
        mouth = ((x - _MOUTH[0]) / _MOUTH[2]) ** 2 + ((y - _MOUTH[1]) / _MOUTH[3]) ** 2 < 1
        colour[front & eyes], colour[front & mouth] = _EYES, _LIPS
        detail = 0.5 * (self.detail.albedo(points) - self.detail.base)
        return np.clip(colour + detail, 0.03, 1.0)


def body_textures(skeleton: Skeleton, radii: np.ndarray, rng: np.random.Generator) -> tuple:
    """A random texture per bone of a capsule human, the head's with a face: its reference
    pose faces -Y (its left on +X, up +Z)."""
    textures = [random_texture(rng) for _ in radii]
    head = skeleton.bone_names.index("head")
    centre = skeleton.positions[skeleton.index("head")]
    textures[head] = FaceTexture(
        textures[head], centre, np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]), radii[head]
    )
    return tuple(textures)
