from __future__ import annotations

import numpy as np
import pytest

from tapa_shared import images
from tapa_shared.errors import ErrorCode, TapaError


@pytest.mark.parametrize("encoding", ["raw", "png"])
def test_lossless_round_trip(encoding):
    rgb = np.random.default_rng(0).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    assert np.array_equal(images.from_image(images.to_image(rgb, encoding)), rgb)


def test_raw_float_and_int_planes():
    depth = np.linspace(0, 5, 12, dtype=np.float32).reshape(3, 4)
    assert np.array_equal(images.from_image(images.to_image(depth))[:, :, 0], depth)


def test_jpeg_keeps_shape():
    rgb = np.full((16, 16, 3), 128, np.uint8)
    assert images.from_image(images.to_image(rgb, "jpeg")).shape == (16, 16, 3)


def test_wrong_byte_count_is_a_bad_image():
    img = images.to_image(np.zeros((4, 4, 3), np.uint8))
    img.data = img.data[:-1]
    with pytest.raises(TapaError) as info:
        images.from_image(img)
    assert info.value.code == ErrorCode.BAD_IMAGE


def test_corrupt_png_is_a_bad_image():
    img = images.to_image(np.zeros((4, 4, 3), np.uint8), "png")
    img.data = b"\x89PNG garbage"
    with pytest.raises(TapaError) as info:
        images.from_image(img)
    assert info.value.code == ErrorCode.BAD_IMAGE


def test_a_png_declaring_a_huge_image_is_refused_before_decoding():
    """A 20 MP PNG of zeros compresses to a few kB: the header is checked against the message first."""
    import io

    from PIL import Image as PILImage

    buf = io.BytesIO()
    PILImage.new("RGB", (5000, 4000)).save(buf, "PNG")
    small = images.to_image(np.zeros((16, 16, 3), np.uint8), "png")
    small.data = buf.getvalue()
    assert len(small.data) < 200_000
    with pytest.raises(TapaError) as info:
        images.from_image(small)
    assert info.value.code == ErrorCode.BAD_IMAGE and "header says 5000×4000" in info.value.message
