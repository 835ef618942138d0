"""Makes the checked-in AprilTag test images: five 36h11 tags (ids 0-4) on a constant-curvature arc.

The chain angle (first link to last link) is 3/4 of the arc's total bend; the arcs here bend
counter-clockwise as viewed (upwards in the image), by 0 and 40 deg, so the chain angles are 0 and +30 deg.
"""

import math
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).parent


def make(bend_deg: float, name: str) -> None:
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    img = np.full((700, 900), 255, np.uint8)
    spacing, size = 150.0, 80
    kappa = math.radians(bend_deg) / (4 * spacing) if bend_deg else 0.0
    for k in range(5):
        s = k * spacing
        if kappa:
            x, y = math.sin(kappa * s) / kappa, (1 - math.cos(kappa * s)) / kappa
        else:
            x, y = s, 0.0
        cx, cy = int(round(120 + x)), int(round(560 - y))     # image y grows downwards: bend upwards
        img[cy - size // 2: cy + size // 2, cx - size // 2: cx + size // 2] = cv2.aruco.generateImageMarker(d, k, size)
    cv2.imwrite(str(HERE / name), img)


if __name__ == "__main__":
    make(0.0, "apriltag_chain_0deg.png")
    make(40.0, "apriltag_chain_30deg.png")
