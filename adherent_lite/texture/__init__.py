"""Tactile texture classification on the iCub palm skin (thesis Appendix A).

Taught in ``book/A1_texture_classification.ipynb``.

The iCub team's entry for the Texture Task of the ANA Avatar XPRIZE finals told a plain rock from
a rough one by pressing the robot's palm on it: the 48 palm taxels become a 9×11 grayscale image
(Figs. A.1, A.3) classified frame by frame by an AlexNet-like CNN scaled down by 32, trained with
Adam, batch 32, 25 epochs; the thesis reports 78 % test accuracy on about 40 real contacts (Fig. A.4).

* :mod:`~adherent_lite.texture.layout` — the palm layout (taxel → pixel, positions in mm),
  frame ↔ image conversion, activation statistics;
* :mod:`~adherent_lite.texture.dataset` — :class:`ContactDataset`, the contact-level split, the
  CSV/NPZ skin-log reader and writer, contact segmentation of raw streams;
* :mod:`~adherent_lite.texture.synthetic` — the seeded synthetic contact generator (the thesis
  data is not public: everything trained here is trained on **synthetic** data);
* :mod:`~adherent_lite.texture.model` — :class:`TextureNet`;
* :mod:`~adherent_lite.texture.train` — training, prediction, metrics, inference timing.

torch is imported by this subpackage only (``import adherent_lite`` stays light).

>>> from adherent_lite import texture
>>> data = texture.synthetic_contacts(n_per_class=2, seed=0)
>>> data.images.shape[1:], sorted(set(data.labels.tolist()))
((9, 11), [0, 1])
"""

from adherent_lite.texture.dataset import (
    CLASSES,
    ContactDataset,
    read_skin_log,
    segment_contacts,
    split_by_contact,
    write_skin_log,
)
from adherent_lite.texture.layout import (
    IMAGE_SHAPE,
    N_TAXELS,
    ActivationStats,
    PalmLayout,
    activation_stats,
    check_images,
    frames_to_images,
    images_to_frames,
    palm_ascii,
    palm_layout,
)
from adherent_lite.texture.model import TextureNet, layer_summary, n_parameters
from adherent_lite.texture.synthetic import synthetic_contacts
from adherent_lite.texture.train import (
    Metrics,
    TrainingHistory,
    accuracy,
    confusion_matrix,
    evaluate,
    inference_time_per_image,
    predict,
    predict_proba,
    train_classifier,
)

__all__ = [
    "CLASSES", "ContactDataset", "read_skin_log", "segment_contacts", "split_by_contact", "write_skin_log",
    "IMAGE_SHAPE", "N_TAXELS", "ActivationStats", "PalmLayout", "activation_stats", "check_images",
    "frames_to_images", "images_to_frames", "palm_ascii", "palm_layout",
    "TextureNet", "layer_summary", "n_parameters",
    "synthetic_contacts",
    "Metrics", "TrainingHistory", "accuracy", "confusion_matrix", "evaluate", "inference_time_per_image",
    "predict", "predict_proba", "train_classifier",
]
