"""The encoder's pixel format, apart from the encoder: a render worker converts its frames
without importing PyAV (FFmpeg's libraries, ~0.1 s CPU of each worker's start)."""

from __future__ import annotations

import cv2
import numpy as np


def to_i420(frame_bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 (H, W, 3) → the encoder's planar YUV 4:2:0 (BT.601, limited range, as FFmpeg's
    own conversion), (H·3/2, W) uint8: Y, then U and V at half resolution (chroma averaged over
    2×2 pixels). OpenCV's conversion is ~4× cheaper than FFmpeg's, and a render worker that
    sends this sends half the bytes of the BGR frame."""
    return cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YUV_I420)
