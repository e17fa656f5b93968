"""Frames on the wire: numpy arrays <-> ``Image`` messages (raw, PNG or JPEG)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image as PILImage

from .errors import ErrorCode, TapaError
from .schemas import Image, ImageEncoding

MAX_PIXELS = 4096 * 4096


def to_image(array: np.ndarray, encoding: ImageEncoding = "raw", quality: int = 90) -> Image:
    """Wrap an H×W or H×W×C array. PNG/JPEG only for uint8 RGB/grey (JPEG is lossy)."""
    if array.ndim == 2:
        array = array[:, :, None]
    height, width, channels = array.shape
    dtype = str(array.dtype)
    if encoding == "raw":
        data = np.ascontiguousarray(array).tobytes()
    else:
        if array.dtype != np.uint8 or channels not in (1, 3):
            raise TapaError(ErrorCode.INVALID, f"{encoding} needs uint8 grey or RGB, got {dtype}×{channels}")
        buf = io.BytesIO()
        pil = PILImage.fromarray(array[:, :, 0] if channels == 1 else array)
        pil.save(buf, format="PNG" if encoding == "png" else "JPEG", quality=quality)
        data = buf.getvalue()
    return Image(encoding=encoding, width=width, height=height, channels=channels, dtype=dtype, data=data)


def from_image(image: Image) -> np.ndarray:
    """Decode to an H×W×C array, checking the bytes agree with the declared shape."""
    if image.width * image.height > MAX_PIXELS:
        raise TapaError(ErrorCode.BAD_IMAGE, f"image {image.width}×{image.height} is larger than allowed")
    shape = (image.height, image.width, image.channels)
    if image.encoding == "raw":
        dtype = np.dtype(image.dtype)
        expected = image.width * image.height * image.channels * dtype.itemsize
        if len(image.data) != expected:
            raise TapaError(
                ErrorCode.BAD_IMAGE,
                f"raw image of {image.width}×{image.height}×{image.channels} {image.dtype} needs {expected} bytes, "
                f"got {len(image.data)}",
            )
        return np.frombuffer(image.data, dtype=dtype).reshape(shape)
    try:
        pil = PILImage.open(io.BytesIO(image.data))  # reads the header only
    except Exception as exc:
        raise TapaError(ErrorCode.BAD_IMAGE, f"{image.encoding} bytes do not decode: {exc}") from None
    # A small PNG can declare a huge image: compare its header with the message before decoding.
    if pil.size != (image.width, image.height):
        raise TapaError(
            ErrorCode.BAD_IMAGE,
            f"the {image.encoding} header says {pil.size[0]}×{pil.size[1]}, "
            f"the message says {image.width}×{image.height}",
        )
    try:
        pil.load()
    except Exception as exc:
        raise TapaError(ErrorCode.BAD_IMAGE, f"{image.encoding} bytes do not decode: {exc}") from None
    array = np.asarray(pil)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.shape != shape:
        raise TapaError(ErrorCode.BAD_IMAGE, f"decoded image is {array.shape}, message says {shape}")
    return array
