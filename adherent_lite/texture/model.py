"""The rock-texture classifier of thesis Appendix A: an AlexNet-like CNN scaled down by 32.

Taught in ``book/A1_texture_classification.ipynb``.

Thesis §A customizes AlexNet [Krizhevsky et al.] for 9×11 palm images:

1. 3×3 filters in every convolution, the first included (AlexNet starts with 11×11 and 5×5);
2. five convolutional layers and max pooling **only after the fifth** (AlexNet also pools after
   the first two; the thesis speaks of three);
3. the number of filters and of fully connected units divided by 32 (real-time inference);
4. three fully connected layers, the last with a single unit and a sigmoid (binary output).

The thesis does not list the widths or the layer details; :class:`TextureNet` takes them from the
original implementation (``classifier_images_alexnet.py`` in
github.com/paolo-viceconte/rock_classifier), whose full-size widths are 96-256-512-1024-1024
filters and 3072-4096 units — those of a common Keras "AlexNet", not the 96-256-384-384-256 /
4096-4096 of the paper — each layer followed by batch normalization and ReLU, with dropout 0.5
after the two hidden fully connected layers and a 2×2 max pooling. Divided by 32 (floor):

    conv 3 → conv 8 → conv 16 → conv 32 → conv 32 → maxpool 2×2 → fc 96 → fc 128 → fc 1 → sigmoid

Two deviations from that implementation, both outside what the thesis specifies: (i) every 3×3
convolution keeps the 9×11 size ('same' padding, pooled to 4×5), whereas the original adds an
extra ring of zeros before convolutions 3–5 (maps grow to 15×17): on 9×11 inputs that ring only
adds padding pixels and more than doubles the CPU cost of training; (ii) there is no batch
normalization between the last linear layer and the sigmoid (the original has one): it re-centres
the single logit on every minibatch, and removing it changed the test accuracy by less than two
points in our runs. Inputs are raw readings in [0, 255]; the network divides them by 255 as the
original does. Peer equivalent: ``torchvision.models.AlexNet`` (11×11/5×5 filters, three
poolings, adaptive pooling to 6×6, 1000 softmax outputs).

>>> import torch
>>> net = TextureNet().eval()
>>> net(torch.zeros(4, 9, 11)).shape
torch.Size([4])
>>> sum(p.numel() for p in net.parameters())
90021
"""

from __future__ import annotations

import torch
from torch import nn

from adherent_lite.checks import as_count, as_real
from adherent_lite.texture.layout import IMAGE_SHAPE

CONV_WIDTHS_FULL = (96, 256, 512, 1024, 1024)
"""Filters of the five convolutions before scaling (original implementation)."""

FC_WIDTHS_FULL = (3072, 4096)
"""Units of the two hidden fully connected layers before scaling (original implementation)."""

CONV_PADDING = (1, 1, 1, 1, 1)
"""Zero padding of each 3×3 convolution ('same': the maps stay 9×11 until the pooling)."""

DTYPE = torch.float32


class TextureNet(nn.Module):
    """AlexNet-like plain/rough classifier for 9×11 palm images (thesis §A).

    ``width_divisor`` scales every layer (32 in the thesis; 1 gives the full-size network),
    ``dropout`` is the drop probability after the two hidden fully connected layers.
    ``forward`` returns the probability of *rough* (class 1), shape (N,); :meth:`logits` the
    value before the sigmoid.
    """

    def __init__(self, width_divisor: int = 32, dropout: float = 0.5):
        super().__init__()
        width_divisor = as_count(width_divisor, "width_divisor")
        dropout = as_real(dropout, "dropout", low=0, high=1, high_open=True)
        convs = [max(1, w // width_divisor) for w in CONV_WIDTHS_FULL]
        fcs = [max(1, w // width_divisor) for w in FC_WIDTHS_FULL]
        self.width_divisor = width_divisor
        layers, c_in = [], 1
        h, w = IMAGE_SHAPE
        for c_out, pad in zip(convs, CONV_PADDING):
            layers += [nn.Conv2d(c_in, c_out, 3, padding=pad, dtype=DTYPE), nn.BatchNorm2d(c_out, dtype=DTYPE), nn.ReLU()]
            c_in, h, w = c_out, h + 2 * pad - 2, w + 2 * pad - 2
        layers.append(nn.MaxPool2d(2))
        self.features = nn.Sequential(*layers)
        n_flat = c_in * (h // 2) * (w // 2)
        head, n_in = [nn.Flatten()], n_flat
        for n_out in fcs:
            head += [nn.Linear(n_in, n_out, dtype=DTYPE), nn.BatchNorm1d(n_out, dtype=DTYPE), nn.ReLU(), nn.Dropout(dropout)]
            n_in = n_out
        head.append(nn.Linear(n_in, 1, dtype=DTYPE))
        self.classifier = nn.Sequential(*head)
        self.output = nn.Sigmoid()
        self.feature_shape = (c_in, h // 2, w // 2)

    @staticmethod
    def _check_input(x) -> torch.Tensor:
        if not isinstance(x, torch.Tensor):
            raise TypeError(f"x must be a torch.Tensor of palm images; got {type(x).__name__} (use predict_proba for arrays)")
        if x.ndim == 3:
            x = x.unsqueeze(1)
        if x.ndim != 4 or tuple(x.shape[1:]) != (1, *IMAGE_SHAPE) or x.shape[0] < 1:
            raise ValueError(f"x must have shape (N, 9, 11) or (N, 1, 9, 11) with N >= 1; got {tuple(x.shape)}")
        if x.is_complex() or x.dtype == torch.bool:
            raise TypeError(f"x must hold real skin readings; got dtype {x.dtype}")
        x = x.to(DTYPE)
        if not torch.isfinite(x).all():
            raise ValueError("x must be finite; got NaN or inf readings")
        return x

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """Pre-sigmoid output (N,) for readings ``x`` in [0, 255], shape (N, 9, 11) or (N, 1, 9, 11)."""
        x = self._check_input(x) / 255.0
        return self.classifier(self.features(x)).squeeze(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Probability that each image comes from a rough rock, shape (N,)."""
        return self.output(self.logits(x))


def layer_summary(net: TextureNet) -> list[tuple[str, str]]:
    """(kind, details) of every convolution, pooling and fully connected layer, in order."""
    if not isinstance(net, TextureNet):
        raise TypeError(f"net must be a TextureNet; got {type(net).__name__}")
    rows = []
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            rows.append(("conv", f"{m.in_channels}→{m.out_channels}, {m.kernel_size[0]}×{m.kernel_size[1]}, pad {m.padding[0]}"))
        elif isinstance(m, nn.MaxPool2d):
            rows.append(("maxpool", f"{m.kernel_size}×{m.kernel_size}"))
        elif isinstance(m, nn.Linear):
            rows.append(("fc", f"{m.in_features}→{m.out_features}"))
        elif isinstance(m, nn.Sigmoid):
            rows.append(("sigmoid", ""))
    return rows


def n_parameters(net: nn.Module) -> int:
    """Number of trainable parameters."""
    return int(sum(p.numel() for p in net.parameters() if p.requires_grad))
