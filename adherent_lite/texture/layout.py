"""The iCub palm skin as a 9×11 grayscale image (thesis Appendix A, Figs. A.1 and A.3).

Taught in ``book/A1_texture_classification.ipynb``.

Each sensorized iCub hand palm carries 48 capacitive taxels; the skin driver streams them as
channels 96–143 of the hand skin port, every reading in [0, 255] (higher = more pressure). The
thesis places each taxel on one pixel of a 9×11 image and pads the pixels outside the skin with
zeros (black), so that an ordinary 2D convolutional network can read a palm frame (Fig. A.3).

Where the layout comes from. The thesis figures themselves are not reproduced in the text, so the
pixel of every taxel is taken from the discretization published with the original
implementation (``palm_taxel_discrete_indexes_{L,R}.txt`` and ``palm_taxel_indexes_{L,R}.txt`` in
github.com/paolo-viceconte/rock_classifier, commit a50086d): the same 48 pixels are used for both
hands, only the channel → pixel assignment differs. The same files give the position of every
taxel on the palm in millimetres (drawing frame: x to the right, y up, about 5 mm pitch), which
the synthetic contact generator uses to place pressure on the real geometry. The image has row 0
at the finger side; the skin is wide under the fingers and narrows towards the wrist (Fig. A.1b):

>>> print(palm_ascii())
###########
.########..
..########.
.....#####.
.....#####.
.....####..
.....####..
......##...
......#....
>>> layout = palm_layout("left")
>>> int(layout.mask.sum()), layout.mask.shape
(48, (9, 11))
>>> frames = np.zeros((1, 48), dtype=np.uint8); frames[0, 29] = 200   # channel 96 + 29
>>> np.argwhere(frames_to_images(frames, layout)[0] == 200).tolist()   # top-left pixel
[[0, 0]]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from adherent_lite.checks import as_choice, as_finite_array, as_real

N_TAXELS = 48
"""Taxels of one iCub palm (thesis Fig. A.1b)."""

IMAGE_SHAPE = (9, 11)
"""Rows × columns of the palm image (thesis §A, Fig. A.3)."""

FIRST_CHANNEL = 96
"""Skin-port channel of taxel 0: the palm taxels are channels 96–143 of the hand skin (Fig. A.1b)."""

HANDS = ("left", "right")

# (row, col, x_mm, y_mm, left-hand taxel, right-hand taxel) for each of the 48 skin pixels; taxel
# k is skin channel 96 + k. Positions and pixels from the original implementation (module docstring).
_PIXELS = (
    (0, 0, 1.5, 6.5, 29, 27), (0, 1, 6.5, 6.0, 28, 26), (0, 2, 11.5, 6.0, 30, 25),
    (0, 3, 16.5, 6.0, 31, 24), (0, 4, 21.5, 6.0, 33, 31), (0, 5, 27.0, 6.0, 6, 6),
    (0, 6, 32.0, 6.0, 7, 3), (0, 7, 37.0, 6.0, 8, 2), (0, 8, 42.0, 5.5, 9, 1),
    (0, 9, 47.0, 4.5, 10, 0), (0, 10, 51.7, 4.0, 11, 11), (1, 1, 6.5, 1.0, 27, 29),
    (1, 2, 11.5, 1.0, 26, 28), (1, 3, 16.5, 1.0, 32, 32), (1, 4, 21.5, 1.0, 34, 33),
    (1, 5, 27.0, 1.0, 3, 7), (1, 6, 32.0, 1.0, 1, 8), (1, 7, 37.0, 1.0, 4, 4),
    (1, 8, 42.0, 0.0, 5, 5), (2, 2, 9.5, -2.0, 35, 35), (2, 3, 14.5, -0.6, 25, 30),
    (2, 4, 21.5, -4.0, 24, 34), (2, 5, 27.0, -3.5, 2, 9), (2, 6, 32.0, -3.5, 0, 10),
    (2, 7, 37.5, -4.5, 17, 16), (2, 8, 42.0, -5.5, 20, 15), (2, 9, 46.5, -8.0, 21, 14),
    (3, 5, 27.0, -9.0, 15, 20), (3, 6, 32.0, -9.0, 14, 21), (3, 7, 37.0, -9.0, 16, 17),
    (3, 8, 42.0, -10.5, 19, 19), (3, 9, 47.0, -13.0, 22, 13), (4, 5, 28.0, -14.5, 46, 47),
    (4, 6, 33.0, -14.5, 47, 46), (4, 7, 38.0, -14.0, 13, 22), (4, 8, 43.0, -16.0, 18, 18),
    (4, 9, 47.5, -18.0, 12, 12), (5, 5, 28.0, -19.5, 45, 36), (5, 6, 33.0, -19.5, 42, 42),
    (5, 7, 38.0, -19.5, 36, 45), (5, 8, 43.5, -20.0, 23, 23), (6, 5, 28.0, -24.5, 44, 37),
    (6, 6, 33.0, -24.5, 40, 38), (6, 7, 38.0, -24.5, 38, 41), (6, 8, 43.0, -26.0, 37, 44),
    (7, 6, 35.0, -29.0, 41, 39), (7, 7, 40.0, -29.5, 39, 40), (8, 6, 37.0, -32.5, 43, 43),
)


@dataclass(frozen=True)
class PalmLayout:
    """Where each taxel of one palm sits, in the image and on the hand.

    ``pixels[k]`` is the (row, col) of taxel k (skin channel 96 + k) in the 9×11 image,
    ``positions_mm[k]`` its centre on the palm in millimetres, ``mask`` the 9×11 boolean image
    that is True on the 48 skin pixels (the padding is False).
    """

    hand: str
    pixels: np.ndarray
    positions_mm: np.ndarray
    mask: np.ndarray

    @property
    def channels(self) -> np.ndarray:
        """Skin-port channel of every taxel (96 … 143)."""
        return FIRST_CHANNEL + np.arange(N_TAXELS)


def palm_layout(hand: str = "left") -> PalmLayout:
    """The palm layout of the ``"left"`` or ``"right"`` iCub hand (thesis Figs. A.1b, A.3).

    >>> palm_layout("right").pixels[0].tolist()   # right-hand taxel 0 (channel 96)
    [0, 9]
    """
    as_choice(hand, "hand", HANDS)
    table = np.array(_PIXELS)
    column = 4 if hand == "left" else 5
    order = np.argsort(table[:, column])
    pixels = table[order, :2].astype(np.int64)
    positions = table[order, 2:4].astype(np.float64)
    mask = np.zeros(IMAGE_SHAPE, dtype=bool)
    mask[pixels[:, 0], pixels[:, 1]] = True
    for arr in (pixels, positions, mask):
        arr.setflags(write=False)
    return PalmLayout(hand=hand, pixels=pixels, positions_mm=positions, mask=mask)


def palm_ascii(layout: PalmLayout | None = None) -> str:
    """The skin mask as text: ``#`` for a taxel pixel, ``.`` for padding."""
    mask = check_layout(layout).mask
    return "\n".join("".join("#" if v else "." for v in row) for row in mask)


def check_layout(layout) -> PalmLayout:
    """``layout`` itself if it is a :class:`PalmLayout`; None gives the left palm's."""
    if layout is None:
        return palm_layout("left")
    if not isinstance(layout, PalmLayout):
        raise TypeError(f"layout must be a PalmLayout (see palm_layout()); got {type(layout).__name__}")
    return layout


def _check_readings(x, name: str, shape_tail: tuple[int, ...], what: str) -> np.ndarray:
    """A real array of shape (N, *shape_tail) with finite values in [0, 255], returned as uint8.

    Float readings are rounded to the nearest integer (the skin driver outputs 8-bit values).
    """
    arr = np.asarray(x)
    if arr.dtype == bool:
        raise TypeError(f"{name} must be a real numeric array of skin readings; got dtype bool")
    arr = as_finite_array(arr, name, dtype=arr.dtype)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail or arr.shape[0] < 1:
        hint = f"; use {name}[None] for a single {what}" if arr.shape == shape_tail else ""
        raise ValueError(f"{name} must have shape (N, {', '.join(map(str, shape_tail))}) with N >= 1; got {arr.shape}{hint}")
    lo, hi = arr.min(), arr.max()
    if lo < 0 or hi > 255:
        raise ValueError(f"{name} must hold skin readings in [0, 255]; got values in [{lo}, {hi}]")
    if arr.dtype == np.uint8:
        return arr
    return np.rint(arr).astype(np.uint8)


def check_images(images, name: str = "images", layout: PalmLayout | None = None) -> np.ndarray:
    """Validate palm images: shape (N, 9, 11), readings in [0, 255], zero padding; returns uint8.

    Raises TypeError for a non-numeric array and ValueError for a wrong shape, NaN, values out of
    range or a non-zero pixel outside the skin.
    """
    arr = _check_readings(images, name, IMAGE_SHAPE, "image")
    pad = arr[:, ~check_layout(layout).mask]
    if pad.any():
        n_bad = int(np.count_nonzero(pad.any(axis=1)))
        raise ValueError(
            f"{name}: {n_bad} image(s) have non-zero pixels outside the palm skin; the padding must be 0 (Fig. A.3)"
        )
    return arr


def frames_to_images(frames, layout: PalmLayout | None = None) -> np.ndarray:
    """Place 48-taxel frames (N, 48) — taxel k = skin channel 96 + k — on 9×11 uint8 images.

    The inverse of :func:`images_to_frames`. Pixels outside the skin are 0 (thesis Fig. A.3).
    """
    layout = check_layout(layout)
    frames = _check_readings(frames, "frames", (N_TAXELS,), "frame")
    images = np.zeros((frames.shape[0], *IMAGE_SHAPE), dtype=np.uint8)
    images[:, layout.pixels[:, 0], layout.pixels[:, 1]] = frames
    return images


def images_to_frames(images, layout: PalmLayout | None = None) -> np.ndarray:
    """Read the 48 taxels (N, 48) back out of palm images (N, 9, 11), in channel order 96 … 143."""
    layout = check_layout(layout)
    images = check_images(images, "images", layout)
    return images[:, layout.pixels[:, 0], layout.pixels[:, 1]].copy()


class ActivationStats(NamedTuple):
    """Per-frame summary of which taxels are active (reading >= threshold).

    ``n_active``: active taxels; ``n_blobs``: connected groups of active pixels (8-neighbourhood
    on the image grid); ``n_isolated``: active pixels with no active 8-neighbour.
    """

    n_active: np.ndarray
    n_blobs: np.ndarray
    n_isolated: np.ndarray


def activation_stats(images, threshold: float = 30.0) -> ActivationStats:
    """Count active taxels, blobs and isolated activations in each palm image.

    These numbers quantify the observation of thesis §A (Fig. A.3) that a rough rock activates
    sparser, patchier taxels than a plain one. Connectivity is taken on the image grid, i.e. the
    neighbourhood the first 3×3 convolution sees.

    >>> img = np.zeros((1, 9, 11), dtype=np.uint8)
    >>> img[0, 0, 0:3] = 100; img[0, 4, 7] = 90          # a 3-pixel blob and a lone pixel
    >>> s = activation_stats(img)
    >>> s.n_active.tolist(), s.n_blobs.tolist(), s.n_isolated.tolist()
    ([4], [2], [1])
    """
    from scipy import ndimage

    images = check_images(images, "images")
    threshold = as_real(threshold, "threshold", low=0, high=255, low_open=True)
    active = images >= threshold
    eight = np.ones((3, 3), dtype=bool)
    n_blobs = np.array([ndimage.label(a, structure=eight)[1] for a in active], dtype=np.int64)
    neighbours = np.stack([ndimage.convolve(a.astype(np.int64), eight.astype(np.int64), mode="constant") for a in active])
    n_isolated = np.count_nonzero(active & (neighbours == 1), axis=(1, 2))
    return ActivationStats(np.count_nonzero(active, axis=(1, 2)), n_blobs, n_isolated)
