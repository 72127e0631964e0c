"""Tests of adherent_lite.texture (thesis Appendix A): palm layout, synthetic contacts, skin logs,
the AlexNet-like classifier, training and metrics.

Oracles: the taxel positions in millimetres (the image layout must respect the geometry), a
flood-fill written here for the blob counts, a line-by-line re-implementation of the original
contact-extraction rule, hand-written CSV/NPZ files, torch.sigmoid for the output layer, and
counts made by hand for the metrics.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from torch import nn

from adherent_lite import texture
from adherent_lite.texture import model as texture_model

# --- layout --------------------------------------------------------------------------------------


@pytest.mark.parametrize("hand", ["left", "right"])
def test_layout_has_48_taxels_on_distinct_pixels(hand):
    lay = texture.palm_layout(hand)
    assert lay.mask.shape == (9, 11) and lay.mask.dtype == bool
    assert int(lay.mask.sum()) == 48
    assert len({tuple(p) for p in lay.pixels.tolist()}) == 48
    assert lay.mask[lay.pixels[:, 0], lay.pixels[:, 1]].all()
    assert lay.channels.tolist() == list(range(96, 144))  # sensor indexes of Fig. A.1b


def test_both_hands_share_the_image_and_the_geometry_but_not_the_channel_order():
    left, right = texture.palm_layout("left"), texture.palm_layout("right")
    assert (left.mask == right.mask).all()
    by_pixel = lambda lay: {tuple(p): tuple(x) for p, x in zip(lay.pixels.tolist(), lay.positions_mm.tolist())}
    assert by_pixel(left) == by_pixel(right)
    assert (left.pixels != right.pixels).any()


def test_image_layout_respects_the_palm_geometry():
    """Columns grow with x and rows grow downwards (decreasing y), pixel pitch ≈ taxel pitch."""
    lay = texture.palm_layout("left")
    r, c = lay.pixels[:, 0], lay.pixels[:, 1]
    x, y = lay.positions_mm[:, 0], lay.positions_mm[:, 1]
    for i in range(48):
        same_row = (r == r[i]) & (c > c[i])
        assert (x[same_row] > x[i]).all()
        same_col = (c == c[i]) & (r > r[i])
        assert (y[same_col] < y[i]).all()
    # horizontally adjacent pixels are neighbouring taxels (pitch ≈ 5 mm, at most 8 mm apart)
    for i in range(48):
        j = np.flatnonzero((r == r[i]) & (c == c[i] + 1))
        if j.size:
            assert 4.0 < np.hypot(x[j[0]] - x[i], y[j[0]] - y[i]) < 8.0


def test_frames_images_round_trip_and_zero_padding():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(20, 48)).astype(np.uint8)
    for hand in ("left", "right"):
        lay = texture.palm_layout(hand)
        images = texture.frames_to_images(frames, lay)
        assert images.shape == (20, 9, 11) and images.dtype == np.uint8
        assert not images[:, ~lay.mask].any()
        np.testing.assert_array_equal(texture.images_to_frames(images, lay), frames)
        # taxel k goes to its pixel
        k = 17
        np.testing.assert_array_equal(images[:, lay.pixels[k, 0], lay.pixels[k, 1]], frames[:, k])
    # floats are rounded to 8-bit readings
    np.testing.assert_array_equal(texture.frames_to_images(np.full((1, 48), 99.6))[0][lay.mask], 100)


@pytest.mark.parametrize(
    "bad, err, match",
    [
        (np.zeros((9, 11)), ValueError, r"shape \(N, 9, 11\).*images\[None\]"),
        (np.zeros((3, 11, 9)), ValueError, r"shape \(N, 9, 11\)"),
        (np.zeros((0, 9, 11)), ValueError, r"N >= 1"),
        (np.full((2, 9, 11), np.nan), ValueError, "NaN"),
        (np.full((1, 9, 11), 256.0), ValueError, r"\[0, 255\]"),
        (-np.ones((1, 9, 11)), ValueError, r"\[0, 255\]"),
        (np.zeros((1, 9, 11), dtype=bool), TypeError, "numeric"),
        (np.array([[["a"] * 11] * 9]), TypeError, "numeric"),
    ],
)
def test_check_images_rejects_malformed_input(bad, err, match):
    with pytest.raises(err, match=match):
        texture.check_images(bad)


def test_check_images_rejects_non_zero_padding():
    img = np.zeros((2, 9, 11), dtype=np.uint8)
    img[1, 8, 0] = 5  # bottom-left corner lies outside the skin
    assert not texture.palm_layout().mask[8, 0]
    with pytest.raises(ValueError, match="outside the palm skin"):
        texture.check_images(img)


def test_frames_and_layout_errors():
    with pytest.raises(ValueError, match=r"shape \(N, 48\)"):
        texture.frames_to_images(np.zeros((3, 47)))
    with pytest.raises(ValueError, match="hand must be one of"):
        texture.palm_layout("middle")
    with pytest.raises(TypeError, match="PalmLayout"):
        texture.frames_to_images(np.zeros((1, 48)), layout="left")


def _flood_fill_stats(img, threshold):
    """Independent oracle: blobs and isolated pixels by an explicit 8-connected flood fill."""
    active = {(i, j) for i in range(img.shape[0]) for j in range(img.shape[1]) if img[i, j] >= threshold}
    nbrs = lambda p: {(p[0] + di, p[1] + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)}
    seen, blobs = set(), 0
    for p in active:
        if p in seen:
            continue
        blobs += 1
        stack = [p]
        while stack:
            q = stack.pop()
            if q in seen:
                continue
            seen.add(q)
            stack.extend(nbrs(q) & active - seen)
    isolated = sum(1 for p in active if not nbrs(p) & active)
    return len(active), blobs, isolated


def test_activation_stats_match_a_flood_fill():
    rng = np.random.default_rng(3)
    mask = texture.palm_layout().mask
    images = (rng.integers(0, 256, size=(30, 9, 11)) * (rng.random((30, 9, 11)) < 0.3) * mask).astype(np.uint8)
    stats = texture.activation_stats(images, threshold=40)
    for k in range(30):
        assert (stats.n_active[k], stats.n_blobs[k], stats.n_isolated[k]) == _flood_fill_stats(images[k], 40)
    with pytest.raises(ValueError, match="threshold"):
        texture.activation_stats(images, threshold=0)


# --- synthetic contacts ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def synth():
    return texture.synthetic_contacts(n_per_class=60, seed=0)


def test_synthetic_contacts_shapes_and_counts(synth):
    assert synth.images.dtype == np.uint8 and synth.images.shape[1:] == (9, 11)
    assert synth.labels.shape == synth.contact_ids.shape == (len(synth),)
    assert not synth.images[:, ~texture.palm_layout().mask].any()  # padding stays black
    # n_per_class counts contacts; each contact has 4–12 frames (default), consecutive in the arrays
    assert np.bincount(synth.contact_labels).tolist() == [60, 60]
    assert sorted(synth.contacts.tolist()) == list(range(120))
    lengths = np.bincount(synth.contact_ids)
    assert lengths.min() >= 4 and lengths.max() <= 12
    assert (np.diff(synth.contact_ids) != 0).sum() == 119  # each contact is one run of frames
    d = texture.synthetic_contacts(n_per_class=5, seed=1, frames_per_contact=(7, 7))
    assert len(d) == 70 and np.bincount(d.contact_labels).tolist() == [5, 5]


def test_synthetic_contacts_are_deterministic(synth):
    again = texture.synthetic_contacts(n_per_class=60, seed=0)
    np.testing.assert_array_equal(again.images, synth.images)
    np.testing.assert_array_equal(again.labels, synth.labels)
    np.testing.assert_array_equal(again.contact_ids, synth.contact_ids)
    other = texture.synthetic_contacts(n_per_class=60, seed=1)
    assert len(other) != len(synth) or (other.images != synth.images).any()
    via_generator = texture.synthetic_contacts(n_per_class=60, seed=np.random.default_rng(0))
    np.testing.assert_array_equal(via_generator.images, synth.images)


def test_rough_frames_are_sparser_than_plain_frames(synth):
    """The cue of Fig. A.3: rough rocks light fewer, more scattered taxels than plain ones."""
    s = texture.activation_stats(synth.images, threshold=30)
    plain, rough = synth.labels == 0, synth.labels == 1
    iso_plain, iso_rough = s.n_isolated[plain].mean(), s.n_isolated[rough].mean()
    assert iso_rough > 3 * iso_plain, (iso_rough, iso_plain)
    # blobs per active taxel: a plain contact is one compact blob, a rough one is fragmented
    frag = lambda sel: (s.n_blobs[sel] / np.maximum(s.n_active[sel], 1))[s.n_active[sel] > 0].mean()
    assert frag(rough) > 1.3 * frag(plain), (frag(rough), frag(plain))
    assert s.n_active[plain].mean() > s.n_active[rough].mean()
    # spatial variance of the readings inside the lit area is larger for rough contacts (patchy)
    lit = lambda sel: [img[img >= 30] for img in synth.images[sel] if (img >= 30).sum() >= 3]
    cv = lambda vals: np.mean([v.std() / v.mean() for v in vals])
    assert cv(lit(rough)) > cv(lit(plain))


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(n_per_class=0), ValueError, "n_per_class must be >= 1"),
        (dict(n_per_class=2.5), TypeError, "n_per_class must be an integer"),
        (dict(frames_per_contact=(5, 3)), ValueError, "min <= max"),
        (dict(frames_per_contact=5), TypeError, "pair"),
        (dict(noise_std=-1.0), ValueError, "noise_std"),
        (dict(seed=-3), TypeError, "seed"),
    ],
)
def test_synthetic_contacts_rejects_bad_arguments(kwargs, err, match):
    with pytest.raises(err, match=match):
        texture.synthetic_contacts(**{"n_per_class": 2, **kwargs})


# --- datasets and the contact-level split ---------------------------------------------------------


def test_split_by_contact_has_no_leakage_and_is_stratified(synth):
    train, test = texture.split_by_contact(synth, test_fraction=0.25, seed=4)
    assert set(train.contacts.tolist()).isdisjoint(test.contacts.tolist())
    assert sorted(train.contacts.tolist() + test.contacts.tolist()) == list(range(120))
    assert np.bincount(test.contact_labels).tolist() == [15, 15]
    assert len(train) + len(test) == len(synth)
    # every frame of a contact travels with it
    for c in test.contacts[:5]:
        np.testing.assert_array_equal(test.images[test.contact_ids == c], synth.images[synth.contact_ids == c])
    again = texture.split_by_contact(synth, test_fraction=0.25, seed=4)[1]
    np.testing.assert_array_equal(again.contacts, test.contacts)
    with pytest.raises(ValueError, match="test_fraction"):
        texture.split_by_contact(synth, test_fraction=1.0)
    one_rough = synth.select(np.concatenate([synth.contacts[synth.contact_labels == 0], synth.contacts[synth.contact_labels == 1][:1]]))
    with pytest.raises(ValueError, match="at least 2 rough contacts"):
        texture.split_by_contact(one_rough, 0.2)


def test_contact_dataset_validation():
    img = np.zeros((4, 9, 11), dtype=np.uint8)
    with pytest.raises(ValueError, match="both classes"):
        texture.ContactDataset(img, [0, 1, 1, 1], [5, 5, 6, 6])
    with pytest.raises(ValueError, match="labels must be 0"):
        texture.ContactDataset(img, [0, 2, 1, 1], [5, 5, 6, 6])
    with pytest.raises(ValueError, match=r"labels must have shape \(4,\)"):
        texture.ContactDataset(img, [0, 0, 1], [5, 5, 6, 6])
    with pytest.raises(ValueError, match=r"contact_ids must have shape"):
        texture.ContactDataset(img, [0, 0, 1, 1], [5, 5, 6])
    with pytest.raises(TypeError, match="contact_ids must be integers"):
        texture.ContactDataset(img, [0, 0, 1, 1], ["a", "a", "b", "b"])
    with pytest.raises(ValueError, match="contacts not in the dataset"):
        texture.ContactDataset(img, [0, 0, 1, 1], [5, 5, 6, 6]).select([7])
    d = texture.ContactDataset(img, [0, 0, 1, 1], [5, 5, 6, 6])
    assert not d.images.flags.writeable and img.flags.writeable  # the caller's array is not frozen


def _segment_like_the_original(frames, thr, min_len):
    """Independent oracle: the frame-by-frame state machine of the original ground-truth extraction."""
    out, start, inside = [], -1, False
    norms = np.linalg.norm(frames, axis=1)
    for i, n in enumerate(norms):
        if not inside and n > thr:
            start, inside = i, True
        elif inside and n < thr:
            if i - start > min_len:
                out.append([start, i])
            inside = False
    return out


def test_segment_contacts_matches_the_original_rule():
    rng = np.random.default_rng(5)
    stream = np.zeros((600, 48))
    t = 10
    while t < 560:
        n = int(rng.integers(3, 40))
        stream[t : t + n, rng.integers(48)] = rng.uniform(16, 200)
        t += n + int(rng.integers(2, 30))
    stream += rng.uniform(0, 1.0, stream.shape)  # below-threshold noise
    segs = texture.segment_contacts(stream, norm_threshold=15, min_length=15)
    assert segs.tolist() == _segment_like_the_original(stream, 15, 15)
    assert len(segs) > 3
    with pytest.raises(ValueError, match=r"shape \(T, 48\)"):
        texture.segment_contacts(np.zeros((10, 40)))


# --- skin-log files -------------------------------------------------------------------------------


def _csv_line(cid, label, values):
    return ",".join([str(cid), str(label)] + [str(v) for v in values])


def test_read_skin_log_csv_written_by_hand(tmp_path):
    rng = np.random.default_rng(7)
    frames = rng.integers(0, 256, size=(5, 48))
    lines = [
        "# palm skin log, left hand, channels 96..143",
        "contact_id,label," + ",".join(f"t{k}" for k in range(48)),
        _csv_line(3, "plain", frames[0]),
        _csv_line(3, 0, frames[1]),
        "",
        _csv_line(8, "rough", frames[2]),
        _csv_line(8, "Rough", frames[3]),
        _csv_line(8, 1, frames[4].astype(float)),
    ]
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    d = texture.read_skin_log(path)
    assert d.labels.tolist() == [0, 0, 1, 1, 1] and d.contact_ids.tolist() == [3, 3, 8, 8, 8]
    lay = texture.palm_layout("left")
    for k in range(5):
        expected = np.zeros((9, 11), dtype=np.uint8)
        expected[lay.pixels[:, 0], lay.pixels[:, 1]] = frames[k]
        np.testing.assert_array_equal(d.images[k], expected)
    right = texture.read_skin_log(path, layout=texture.palm_layout("right"))
    assert (right.images != d.images).any()
    np.testing.assert_array_equal(right.frames(texture.palm_layout("right")), frames)


@pytest.mark.parametrize(
    "bad_line, match",
    [
        (_csv_line(1, 0, [0] * 47), r"log\.csv:3: expected 50 comma-separated fields"),
        (_csv_line(1, 0, [0] * 46 + [300, 0]), r"log\.csv:3: taxel readings must be in \[0, 255\]"),
        (_csv_line(1, 0, [0] * 47 + ["nan"]), r"log\.csv:3: taxel readings must be in \[0, 255\]"),
        (_csv_line(1, 0, [0] * 47 + ["x"]), r"log\.csv:3: taxel readings must be numbers"),
        (_csv_line("c1", 0, [0] * 48), r"log\.csv:3: contact_id must be an integer"),
        (_csv_line(1, "smooth", [0] * 48), r"log\.csv:3: label must be 0/plain or 1/rough"),
        (_csv_line(2, 1, [0] * 48), r"log\.csv: contact 2 has frames of both classes"),
    ],
)
def test_read_skin_log_rejects_malformed_csv_with_the_line_number(tmp_path, bad_line, match):
    path = tmp_path / "log.csv"
    path.write_text("\n".join([_csv_line(2, 0, [1] * 48), "# ok so far", bad_line]) + "\n")
    with pytest.raises(ValueError, match=match):
        texture.read_skin_log(path)


def test_read_skin_log_npz_and_round_trips(tmp_path, synth):
    small = synth.select(synth.contacts[:6])
    frames = small.frames()
    np.savez(tmp_path / "log.npz", frames=frames, labels=small.labels, contact_ids=small.contact_ids)
    d = texture.read_skin_log(tmp_path / "log.npz")
    np.testing.assert_array_equal(d.images, small.images)
    for suffix in (".csv", ".npz"):
        path = texture.write_skin_log(tmp_path / f"rt{suffix}", small)
        back = texture.read_skin_log(path)
        np.testing.assert_array_equal(back.images, small.images)
        np.testing.assert_array_equal(back.labels, small.labels)
        np.testing.assert_array_equal(back.contact_ids, small.contact_ids)
    np.savez(tmp_path / "missing.npz", frames=frames, labels=small.labels)
    with pytest.raises(ValueError, match=r"missing arrays \['contact_ids'\]"):
        texture.read_skin_log(tmp_path / "missing.npz")
    np.savez(tmp_path / "short.npz", frames=frames[:, :40], labels=small.labels, contact_ids=small.contact_ids)
    with pytest.raises(ValueError, match=r"short\.npz: frames must have shape \(N, 48\)"):
        texture.read_skin_log(tmp_path / "short.npz")
    with pytest.raises(ValueError, match=r"\.csv or \.npz"):
        texture.read_skin_log(tmp_path / "log.txt")
    with pytest.raises(FileNotFoundError):
        texture.read_skin_log(tmp_path / "absent.csv")
    (tmp_path / "empty.csv").write_text("# nothing\n")
    with pytest.raises(ValueError, match="no data lines"):
        texture.read_skin_log(tmp_path / "empty.csv")


# --- the network ----------------------------------------------------------------------------------


def test_network_structure_follows_appendix_a():
    net = texture.TextureNet()
    mods = [m for m in net.modules() if isinstance(m, (nn.Conv2d, nn.MaxPool2d, nn.Linear, nn.Sigmoid))]
    kinds = [type(m).__name__ for m in mods]
    assert kinds == ["Conv2d"] * 5 + ["MaxPool2d"] + ["Linear"] * 3 + ["Sigmoid"]
    convs = [m for m in mods if isinstance(m, nn.Conv2d)]
    assert all(m.kernel_size == (3, 3) for m in convs)  # 3×3 from the very first layer
    # widths scaled by 32 (floor) from the original implementation's 96-256-512-1024-1024 / 3072-4096
    assert [m.out_channels for m in convs] == [3, 8, 16, 32, 32]
    fcs = [m for m in mods if isinstance(m, nn.Linear)]
    assert [m.out_features for m in fcs] == [96, 128, 1]
    assert fcs[0].in_features == 32 * 4 * 5  # 9×11 maps pooled once (2×2) after conv 5
    assert convs[0].in_channels == 1  # grayscale
    # pooling appears only once, after the fifth convolution's activation
    seq = list(net.features)
    pool_at = [i for i, m in enumerate(seq) if isinstance(m, nn.MaxPool2d)]
    last_conv = max(i for i, m in enumerate(seq) if isinstance(m, nn.Conv2d))
    assert pool_at == [len(seq) - 1] and pool_at[0] > last_conv
    assert texture.layer_summary(net)[-1] == ("sigmoid", "")
    full = texture.TextureNet(width_divisor=1)
    assert [m.out_channels for m in full.modules() if isinstance(m, nn.Conv2d)] == list(texture_model.CONV_WIDTHS_FULL)
    assert texture.n_parameters(full) > 100 * texture.n_parameters(net)


def test_network_output_is_a_sigmoid_probability_per_image():
    torch.manual_seed(0)
    net = texture.TextureNet().eval()
    x = torch.rand(7, 9, 11) * 255
    p = net(x)
    assert p.shape == (7,) and p.dtype == torch.float32
    assert ((p > 0) & (p < 1)).all()
    torch.testing.assert_close(p, torch.sigmoid(net.logits(x)))
    torch.testing.assert_close(net(x.unsqueeze(1)), p)  # (N, 1, 9, 11) accepted too
    torch.testing.assert_close(net(x.to(torch.float64)), p)  # dtype converted, not rejected


@pytest.mark.parametrize(
    "x, err, match",
    [
        (torch.zeros(2, 11, 9), ValueError, r"shape \(N, 9, 11\)"),
        (torch.zeros(9, 11), ValueError, r"shape \(N, 9, 11\)"),
        (torch.zeros(2, 3, 9, 11), ValueError, r"\(N, 1, 9, 11\)"),
        (torch.full((2, 9, 11), float("nan")), ValueError, "finite"),
        (torch.zeros(2, 9, 11, dtype=torch.bool), TypeError, "real"),
        (np.zeros((2, 9, 11)), TypeError, "torch.Tensor"),
    ],
)
def test_network_rejects_malformed_input(x, err, match):
    with pytest.raises(err, match=match):
        texture.TextureNet().eval()(x)


def test_network_rejects_bad_hyperparameters():
    with pytest.raises(ValueError, match="dropout"):
        texture.TextureNet(dropout=1.0)
    with pytest.raises(ValueError, match="width_divisor"):
        texture.TextureNet(width_divisor=0)


# --- training and metrics -------------------------------------------------------------------------


def test_training_is_deterministic_and_restores_torch_state():
    data = texture.synthetic_contacts(n_per_class=6, seed=2, frames_per_contact=(5, 5))
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    rng_state = torch.get_rng_state().clone()
    a = texture.train_classifier(data, seed=3, epochs=2)
    b = texture.train_classifier(data, seed=3, epochs=2)
    c = texture.train_classifier(data, seed=4, epochs=2)
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values()):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    assert any((pa != pc).any() for pa, pc in zip(a.state_dict().values(), c.state_dict().values()) if pa.is_floating_point())
    assert a.history.train_loss == b.history.train_loss and len(a.history.val_loss) == 2
    assert torch.get_num_threads() == threads and torch.are_deterministic_algorithms_enabled() == det
    assert torch.equal(torch.get_rng_state(), rng_state)  # the caller's global RNG is untouched
    assert not a.training  # returned in eval mode
    everything = texture.train_classifier(data, seed=3, epochs=1, val_fraction=0.0)
    assert everything.history.val_loss == [] and everything.history.val_contacts.size == 0
    assert sorted(everything.history.train_contacts.tolist()) == sorted(data.contacts.tolist())


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(epochs=0), ValueError, "epochs"),
        (dict(batch_size=1), ValueError, "batch_size"),
        (dict(lr=-1e-3), ValueError, "lr"),
        (dict(val_fraction=1.0), ValueError, "val_fraction"),
        (dict(seed=-1), TypeError, "seed"),
    ],
)
def test_train_classifier_rejects_bad_arguments(kwargs, err, match):
    data = texture.synthetic_contacts(n_per_class=3, seed=0, frames_per_contact=(2, 2))
    with pytest.raises(err, match=match):
        texture.train_classifier(data, **kwargs)


def test_train_classifier_rejects_non_datasets():
    with pytest.raises(TypeError, match="ContactDataset"):
        texture.train_classifier(np.zeros((10, 9, 11)))


# Measured with this configuration (300 synthetic contacts of 3–5 frames, Appendix-A defaults:
# Adam, batch 32, 25 epochs, seed 0): frame accuracy 0.83 on 80 held-out contacts (seed 99).
# The threshold leaves room for platform-level float differences; chance is 0.5.
ACCURACY_THRESHOLD = 0.75
FPC = (3, 5)


@pytest.fixture(scope="module")
def trained():
    data = texture.synthetic_contacts(n_per_class=150, seed=0, frames_per_contact=FPC)
    model = texture.train_classifier(data, seed=0)
    test = texture.synthetic_contacts(n_per_class=40, seed=99, frames_per_contact=FPC)
    return data, model, test


def test_fixed_seed_training_beats_chance_on_held_out_contacts(trained):
    data, model, test = trained
    h = model.history
    assert h.epochs == 25 and len(h.train_loss) == len(h.val_accuracy) == 25
    assert set(h.train_contacts.tolist()).isdisjoint(h.val_contacts.tolist())  # no leakage in the curves
    assert len(h.train_contacts) + len(h.val_contacts) == 300
    assert h.train_loss[-1] < h.train_loss[0]
    acc = texture.accuracy(model, test)
    assert isinstance(acc, float) and 0.0 <= acc <= 1.0
    assert acc >= ACCURACY_THRESHOLD, acc
    assert np.mean(h.val_accuracy[-5:]) >= 0.7


def test_evaluate_metrics_are_consistent(trained):
    _, model, test = trained
    m = texture.evaluate(model, test)
    pred = texture.predict(model, test.images)
    np.testing.assert_array_equal(m.predictions, pred)
    # hand counts
    assert m.confusion.tolist() == [
        [int(((test.labels == t) & (pred == p)).sum()) for p in (0, 1)] for t in (0, 1)
    ]
    assert m.accuracy == pytest.approx(np.trace(m.confusion) / len(test))
    np.testing.assert_allclose(m.per_class_accuracy, [(pred[test.labels == c] == c).mean() for c in (0, 1)])
    per_contact = [(pred[test.contact_ids == c] == test.labels[test.contact_ids == c]).mean() for c in test.contacts]
    np.testing.assert_allclose(m.contact_accuracy, per_contact)
    assert m.mean_contact_accuracy == pytest.approx(np.mean(per_contact))
    p = texture.predict_proba(model, test.images)
    assert p.shape == (len(test),) and ((p >= 0) & (p <= 1)).all()
    np.testing.assert_array_equal(pred, (p > 0.5).astype(int))
    assert texture.inference_time_per_image(model, test.images, max_images=20) > 0


def test_prediction_rejects_malformed_images(trained):
    _, model, _ = trained
    with pytest.raises(ValueError, match=r"shape \(N, 9, 11\)"):
        texture.predict_proba(model, np.zeros((9, 11)))
    with pytest.raises(ValueError, match="NaN"):
        texture.predict(model, np.full((1, 9, 11), np.nan))
    with pytest.raises(ValueError, match="threshold"):
        texture.predict(model, np.zeros((1, 9, 11)), threshold=1.5)
    with pytest.raises(TypeError, match="TextureNet"):
        texture.predict_proba(nn.Linear(2, 2), np.zeros((1, 9, 11)))
    with pytest.raises(TypeError, match="ContactDataset"):
        texture.accuracy(model, np.zeros((1, 9, 11)))


def test_confusion_matrix_by_hand():
    assert texture.confusion_matrix([0, 1, 1, 0, 1], [0, 0, 1, 0, 1]).tolist() == [[2, 0], [1, 2]]
    with pytest.raises(ValueError, match="same length"):
        texture.confusion_matrix([0, 1], [0])
    with pytest.raises(ValueError, match="0 or 1"):
        texture.confusion_matrix([0, 2], [0, 1])


def test_package_import_stays_light():
    code = "import sys, adherent_lite; assert 'torch' not in sys.modules, 'torch imported by adherent_lite'"
    subprocess.run([sys.executable, "-c", code], check=True)


# --- pictures (smoke tests, headless) --------------------------------------------------------------


def test_plots_draw_the_appendix_figures(trained):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adherent_lite.texture import plots

    _, model, test = trained
    test = test.select(test.contacts[:13])
    m = texture.evaluate(model, test)
    fig = plt.figure()
    axes = plots.plot_contact_predictions(fig, test, m, ncols=6)
    assert axes.shape == (3, 6)  # 13 contacts on a Fig. A.4-style grid, the rest switched off
    assert sum(ax.axison for ax in axes.flat) == 13
    fig2, (a1, a2, a3) = plt.subplots(1, 3)
    plots.plot_palm_layout(a1, a2, texture.palm_layout())
    assert len(a1.texts) == 48 and len(a2.texts) == 48
    plots.plot_confusion(a3, m)
    assert [t.get_text().split("\n")[0] for t in a3.texts] == [str(v) for v in m.confusion.ravel()]
    fig3, (b1, b2) = plt.subplots(1, 2)
    plots.plot_training_curves((b1, b2), model.history, reference_accuracy=0.78)
    assert len(b2.lines) == 3
    with pytest.raises(ValueError, match="outside the palm skin"):
        plots.plot_palm_image(b1, np.full((9, 11), 10, dtype=np.uint8))
    with pytest.raises(ValueError, match="not computed on this dataset"):
        plots.plot_contact_predictions(plt.figure(), test.select(test.contacts[:3]), m)
    plt.close("all")
