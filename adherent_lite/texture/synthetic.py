"""A seeded generator of synthetic palm contacts with plain and rough rocks (thesis Appendix A).

Taught in ``book/A1_texture_classification.ipynb``.

**The data is synthetic.** The thesis trains on real iCub v3 skin recordings (about 150 contacts
per class, Fig. A.2) that are not public; this generator stands in for them so the chapter runs
anywhere. Real logs plug into the same pipeline through :func:`adherent_lite.texture.read_skin_log`.

The model, in the palm's millimetre frame (taxel centres from
:func:`adherent_lite.texture.palm_layout`, about 5 mm apart):

* **Contact.** The operator lowers the palm onto a rock (Fig. A.2): a contact lasts
  ``frames_per_contact`` frames with a force profile ``f = sin(πτ)^q`` that rises, holds and
  releases. The real contacts extracted by the original implementation last 16–48 logger frames;
  the default keeps one frame in four (4–12 frames) to keep CPU training short, and the chapter's
  full mode uses all of them (more frames and more Adam steps: a clearly higher accuracy). The contact centre starts near a random taxel,
  drifts slowly and jitters (hand and rock move a little); the patch has a random orientation and
  an elliptical shape (major semi-axis 8–16 mm at full force, aspect ratio 1–1.8).
* **Hertz scaling.** A smooth convex body pressed with force f touches an ellipse whose semi-axes
  grow as f^(1/3) and whose peak pressure grows as f^(1/3) (Hertz contact), so early and late
  frames are small, faint patches.
* **Plain rock:** a contiguous elliptical dome of pressure (the Hertz profile √(1 − r²)), widened by
  the spreading of the elastomer that covers the taxels and mildly modulated (≤ 15 %) by a
  long-wavelength waviness of the stone surface.
* **Rough rock:** the load is carried by 8–20 asperities scattered under the patch at least 5 mm
  (one taxel pitch) apart; each one is a small pressure spot (0.5–1 mm) blurred by the skin
  (1.2 mm), so it lights one taxel, two adjacent ones, or none if it falls between taxels. An
  asperity only touches once the force-scaled patch covers it, and a random fraction of the dome
  (0–20 %) is added for the flatter parts of the stone that also touch.
* **Readings:** each contact's noiseless field is scaled so its brightest frame peaks at a random
  level in [70, 300] counts (strong presses saturate at 255), Gaussian sensor noise of
  ``noise_std`` counts is added, and the result is clipped to [0, 255] and rounded.

Why this is easier than the thesis data (see the chapter's discussion): the two classes differ by
construction in exactly the cue the thesis reports (sparse vs contiguous activations, Fig. A.3),
the noise is white and stationary, every taxel works and is calibrated, and train and test come
from the same distribution. What keeps it from being trivial: faint frames at the start and end of
every contact, rough rocks whose few touching asperities light one compact group of taxels, plain
rocks pressed partly off the skin.

>>> d = synthetic_contacts(n_per_class=3, seed=0)
>>> d.images.shape[1:], d.images.dtype, np.unique(d.contact_labels, return_counts=True)[1].tolist()
((9, 11), dtype('uint8'), [3, 3])
>>> bool((synthetic_contacts(n_per_class=3, seed=0).images == d.images).all())
True
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_count, as_real, as_rng
from adherent_lite.texture.dataset import ContactDataset
from adherent_lite.texture.layout import PalmLayout, check_layout, frames_to_images

SKIN_SPREAD_MM = 1.2
"""Std of the Gaussian blur of the elastomer cover over the taxels (mm)."""

PATCH_SEMI_AXIS_MM = (8.0, 16.0)
"""Range of the major semi-axis of the contact patch at peak force (mm); aspect ratio in [1, 1.8]."""

ASPERITIES = (8, 20)
"""Range of the number of asperities of a rough rock under the palm."""

ASPERITY_SPACING_MM = 5.0
"""Minimum distance between two asperities of a rough rock (mm), about one taxel pitch."""

ASPERITY_RADIUS_MM = (0.5, 1.0)
"""Range of the std of one asperity's pressure spot before the skin blur (mm)."""

ROUGH_FLAT_FRACTION = (0.0, 0.2)
"""Range of the fraction of the smooth dome that a rough rock adds to its asperities."""

WAVINESS = (0.0, 0.15)
"""Range of the relative amplitude of a plain rock's surface waviness."""

WAVELENGTH_MM = (20.0, 40.0)
"""Range of the wavelength of a plain rock's surface waviness (mm)."""

PEAK_COUNTS = (70.0, 300.0)
"""Range of a contact's peak reading before clipping at 255 (counts)."""


def _check_frames_range(frames_per_contact) -> tuple[int, int]:
    try:
        lo, hi = frames_per_contact
    except (TypeError, ValueError):
        raise TypeError(f"frames_per_contact must be a pair (min, max) of integers; got {frames_per_contact!r}") from None
    lo, hi = as_count(lo, "frames_per_contact[0]"), as_count(hi, "frames_per_contact[1]")
    if lo > hi:
        raise ValueError(f"frames_per_contact must satisfy 1 <= min <= max; got {frames_per_contact!r}")
    return lo, hi


def _rotations(phi: np.ndarray) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (T, 2, 2)


def _asperities(rng: np.random.Generator, k: int, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Up to k asperity positions (patch frame, mm) in the a×b ellipse, ASPERITY_SPACING_MM apart.

    Returns the positions (K, 2) and their normalized elliptical radius (K,) in [0, 1].
    Candidates closer than the spacing to an accepted one are rejected (a few tries per asperity).
    """
    radius = np.sqrt(rng.uniform(0.0, 1.0, 4 * k))  # uniform in the unit disc, then on the ellipse
    angle = rng.uniform(0.0, 2 * np.pi, 4 * k)
    cand = np.stack([a * radius * np.cos(angle), b * radius * np.sin(angle)], -1)
    keep: list[int] = []
    for i in range(cand.shape[0]):
        if all(np.hypot(*(cand[i] - cand[j])) >= ASPERITY_SPACING_MM for j in keep):
            keep.append(i)
            if len(keep) == k:
                break
    return cand[keep], radius[keep]


def _one_contact(rng: np.random.Generator, rough: bool, positions: np.ndarray, n_frames: int, noise_std: float) -> np.ndarray:
    """Readings (n_frames, 48) of one contact, as float before rounding."""
    # force profile and Hertz scaling of size and peak pressure
    tau = (np.arange(n_frames) + 0.5) / n_frames
    force = np.sin(np.pi * tau) ** rng.uniform(0.3, 1.0)
    scale = np.cbrt(force)  # (T,)

    # patch pose: start near a random taxel, slow drift, jitter, slight rotation drift
    centre0 = positions[rng.integers(positions.shape[0])] + rng.normal(0.0, 3.0, 2)
    steps = np.arange(n_frames)[:, None]
    centre = centre0 + steps * rng.normal(0.0, 0.1, 2) + rng.normal(0.0, 0.25, (n_frames, 2))
    phi = rng.uniform(0.0, np.pi) + steps[:, 0] * rng.normal(0.0, 0.005)
    a = rng.uniform(*PATCH_SEMI_AXIS_MM)
    b = a / rng.uniform(1.0, 1.8)
    R = _rotations(phi)
    local = np.einsum("tji,tkj->tki", R, positions[None] - centre[:, None])  # taxels in the patch frame (T, 48, 2)

    def dome(semi_a, semi_b):  # Hertz profile √(1 − r²) on the blurred ellipse, peak ∝ f^(1/3)
        sa = np.sqrt((semi_a * scale) ** 2 + SKIN_SPREAD_MM**2)[:, None]
        sb = np.sqrt((semi_b * scale) ** 2 + SKIN_SPREAD_MM**2)[:, None]
        r2 = (local[..., 0] / sa) ** 2 + (local[..., 1] / sb) ** 2
        return scale[:, None] * np.sqrt(np.clip(1.0 - r2, 0.0, None))

    if not rough:
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        wave = 1.0 + rng.uniform(*WAVINESS) * np.cos(
            2 * np.pi * (local @ direction) / rng.uniform(*WAVELENGTH_MM) + rng.uniform(0, 2 * np.pi)
        )
        field = dome(a, b) * wave
    else:
        q, radius = _asperities(rng, int(rng.integers(ASPERITIES[0], ASPERITIES[1] + 1)), a, b)
        k = q.shape[0]
        height = rng.uniform(0.7, 1.0, k)
        spot = rng.uniform(*ASPERITY_RADIUS_MM, k)
        # an asperity carries load once the force-scaled patch covers it
        support = scale[:, None] * np.clip(1.0 - radius[None] ** 2 / scale[:, None] ** 2, 0.0, None) ** 0.25
        d2 = ((local[:, None, :, :] - q[None, :, None, :]) ** 2).sum(-1)  # (T, K, 48)
        width2 = (spot**2 + SKIN_SPREAD_MM**2)[None, :, None]
        spots = (height[None, :, None] * support[:, :, None] * np.exp(-0.5 * d2 / width2)).sum(1)
        field = spots + rng.uniform(*ROUGH_FLAT_FRACTION) * dome(a, b)

    peak = field.max()
    readings = field * (rng.uniform(*PEAK_COUNTS) / peak if peak > 0 else 0.0)
    readings += rng.normal(0.0, noise_std, readings.shape)
    return readings


def synthetic_contacts(
    n_per_class: int = 150,
    seed: int | np.random.Generator = 0,
    frames_per_contact: tuple[int, int] = (4, 12),
    noise_std: float = 3.0,
    layout: PalmLayout | None = None,
) -> ContactDataset:
    """Synthetic palm contacts: ``n_per_class`` **contacts** of each class, several frames each.

    ``n_per_class`` counts contacts, as the thesis does ("around 150 contacts per class", §A);
    each contact contributes a random number of frames in ``frames_per_contact`` (inclusive), so
    the dataset has about ``2 * n_per_class * mean(frames_per_contact)`` frames. Contacts get ids
    0 … 2·n_per_class − 1 with the classes shuffled among them; frames of a contact are
    consecutive and in temporal order. ``noise_std`` is the sensor noise in counts. Same seed,
    same dataset. See the module docstring for the contact model.
    """
    n_per_class = as_count(n_per_class, "n_per_class")
    lo, hi = _check_frames_range(frames_per_contact)
    noise_std = as_real(noise_std, "noise_std", low=0)
    layout = check_layout(layout)
    rng = as_rng(seed)
    positions = layout.positions_mm
    labels_per_contact = rng.permutation(np.repeat([0, 1], n_per_class))
    frames, labels, ids = [], [], []
    for cid, label in enumerate(labels_per_contact):
        n_frames = int(rng.integers(lo, hi + 1))
        frames.append(_one_contact(rng, bool(label), positions, n_frames, noise_std))
        labels.append(np.full(n_frames, label))
        ids.append(np.full(n_frames, cid))
    readings = np.clip(np.rint(np.concatenate(frames)), 0, 255).astype(np.uint8)
    return ContactDataset(frames_to_images(readings, layout), np.concatenate(labels), np.concatenate(ids))
