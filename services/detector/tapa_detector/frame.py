"""A validated frame: what every backend receives, decoded from a ``DetectRequest``."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import from_image
from tapa_shared.schemas import DetectRequest


@dataclass
class Frame:
    frame_id: str
    rgb: np.ndarray  # H×W×3 uint8
    mask: np.ndarray | None = None  # H×W int32 instance index, -1 for none
    instances: dict[int, str] = field(default_factory=dict)  # instance index -> AI2-THOR objectId
    room: str | None = None
    seed: int = 0  # per-frame seed, see ``frame_seed``

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])


def frame_seed(seed: int, frame_id: str) -> int:
    """Seed of one frame from the request seed and the frame id, so that any replica draws the same noise."""
    digest = hashlib.blake2b(f"{seed}:{frame_id}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little")


def decode_frame(request: DetectRequest, min_side: int) -> Frame:
    """Decode and check image and mask; every problem is a ``TapaError`` with a clear sentence."""
    image = request.image
    if image.width < min_side or image.height < min_side:
        raise TapaError(
            ErrorCode.BAD_IMAGE,
            f"frame {request.frame_id!r} is {image.width}×{image.height}: at least {min_side}×{min_side} is needed",
        )
    if image.dtype != "uint8" or image.channels not in (1, 3, 4):
        raise TapaError(
            ErrorCode.BAD_IMAGE,
            f"frame {request.frame_id!r} must be uint8 grey, RGB or RGBA, got {image.channels}×{image.dtype}",
        )
    rgb = from_image(image)
    if rgb.shape[2] == 1:
        rgb = np.repeat(rgb, 3, axis=2)
    elif rgb.shape[2] == 4:
        rgb = rgb[:, :, :3]
    mask = None
    if request.mask is not None:
        if request.mask.dtype != "int32" or request.mask.channels != 1:
            raise TapaError(
                ErrorCode.BAD_IMAGE,
                f"mask of frame {request.frame_id!r} must be one int32 channel, "
                f"got {request.mask.channels}×{request.mask.dtype}",
            )
        mask = from_image(request.mask)[:, :, 0]
        if mask.shape != rgb.shape[:2]:
            raise TapaError(
                ErrorCode.BAD_IMAGE,
                f"mask of frame {request.frame_id!r} is {mask.shape[1]}×{mask.shape[0]}, "
                f"image is {rgb.shape[1]}×{rgb.shape[0]}",
            )
    for word in request.vocabulary:
        if not word.strip():
            raise TapaError(ErrorCode.INVALID, "vocabulary entries must not be blank")
    return Frame(
        frame_id=request.frame_id,
        rgb=rgb,
        mask=mask,
        instances=dict(request.instances),
        room=request.room,
        seed=frame_seed(request.seed, request.frame_id),
    )
