"""A camera OpenCV can open: an MJPEG stream over HTTP on loopback, rendering the limb's AprilTag
chain (36h11) at the simulated bending angle, or one chain over two limbs (the group's rig: tags 101-109,
the shared base 105 at the frame's centre, each limb bent by its own angle; :class:`TagChain`).

The tags sit on a constant-curvature arc, as on the paper's limb; with five equally spaced tags the
chain angle (first link to last link, what the camera driver measures) is 3/4 of the arc's total
bend, so the arc is drawn bent by 4/3 of theta. Frames show the limb's true angle: the camera path
(JPEG, HTTP, ``cv2.VideoCapture``, tag detection) adds its own latency and error, as a real one does.
Each frame carries a little sensor noise (a real sensor's frames are never bit-identical, which
is how the driver tells a frozen camera from a still limb). Faults: ``freeze`` (the same frame
again and again), ``drop`` (no frames), ``lose_tag`` (the last tag hidden).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import asdict, dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable, Mapping

import numpy as np

from smasense.emulate.loopback import LoopbackServer
from smasense.geometry import TagChain

log = logging.getLogger(__name__)

WIDTH, HEIGHT = 640, 400
SPACING_PX, TAG_PX = 110.0, 60
ORIGIN = (70.0, 340.0)


CHAIN_SIZE = (1040, 480)     # a chain over two limbs: four spacings either side of the base, bent either way


def render_chain(theta_deg: float, tags: list[int], *, hide: frozenset[int] | set[int] = frozenset(),
                 origin: tuple[float, float] = ORIGIN) -> np.ndarray:
    """A grayscale frame of the tag chain bent so that its chain angle is ``theta_deg`` (ccw as viewed);
    ``origin``: the first tag's centre (mid-height for a limb that bends both ways)."""
    return render_arcs([(list(tags), 0.0, theta_deg)], origin, (WIDTH, HEIGHT), hide)


def render_tag_chain(chain: TagChain, theta_deg: Mapping[str, float], *, hide: frozenset[int] | set[int] = frozenset(),
                     origin: tuple[float, float] | None = None) -> np.ndarray:
    """A frame of ``chain`` with each limb at its angle: one limb as :func:`render_chain`; two from the shared
    base at the frame's centre, the first limb drawn leftwards (walked from its base outwards, so against
    its chain order: its angle's sign turns) and the second rightwards."""
    if len(chain.limbs) == 1:
        return render_chain(theta_deg[chain.limbs[0]], list(chain.tags), hide=hide, origin=origin or ORIGIN)
    first, second = (chain.segments()[limb] for limb in chain.limbs)
    w, h = CHAIN_SIZE
    return render_arcs([(list(reversed(first)), 180.0, -theta_deg[chain.limbs[0]]),
                        (list(second), 0.0, theta_deg[chain.limbs[1]])], origin or (w / 2, h / 2), CHAIN_SIZE, hide)


def render_arcs(arcs: list[tuple[list[int], float, float]], origin: tuple[float, float], size: tuple[int, int],
                hide: frozenset[int] | set[int] = frozenset()) -> np.ndarray:
    """Tags on constant-curvature arcs from ``origin``: each arc's tags in walking order, its heading at the
    origin (deg, ccw as viewed from +x) and the chain angle it bends by (first link to last, ccw)."""
    import cv2

    width, height = size
    img = np.full((height, width), 255, np.uint8)
    half = TAG_PX // 2
    for tags, heading_deg, theta in arcs:
        n = len(tags)
        h0 = math.radians(heading_deg)
        bend = math.radians(theta) * (n - 1) / (n - 2)          # total bend of the arc
        kappa = bend / ((n - 1) * SPACING_PX) if abs(bend) > 1e-9 else 0.0
        for k, tag in enumerate(tags):
            s = k * SPACING_PX
            if kappa:
                x = (math.sin(h0 + kappa * s) - math.sin(h0)) / kappa
                y = (math.cos(h0) - math.cos(h0 + kappa * s)) / kappa
            else:
                x, y = s * math.cos(h0), s * math.sin(h0)
            cx, cy = origin[0] + x, origin[1] - y                    # image y down: bend upwards
            x0, y0 = int(math.floor(cx)) - half - 1, int(math.floor(cy)) - half - 1
            if tag in hide or not (0 <= x0 and x0 + TAG_PX + 3 <= width and 0 <= y0 and y0 + TAG_PX + 3 <= height):
                continue
            # placed at sub-pixel precision (a rounded position would cost up to 0.5 deg of chain angle)
            fx, fy = cx - math.floor(cx), cy - math.floor(cy)
            shift = np.array([[1, 0, 1 + fx], [0, 1, 1 + fy]], np.float32)
            patch = cv2.warpAffine(_marker(tag), shift, (TAG_PX + 3, TAG_PX + 3), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=255)
            img[y0: y0 + TAG_PX + 3, x0: x0 + TAG_PX + 3] = patch
    return img


_MARKERS: dict[int, np.ndarray] = {}
_DICT = None


def _dictionary():
    global _DICT
    if _DICT is None:
        import cv2

        _DICT = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    return _DICT


def _marker(tag: int) -> np.ndarray:
    if tag not in _MARKERS:
        import cv2

        _MARKERS[tag] = cv2.aruco.generateImageMarker(_dictionary(), tag, TAG_PX)
    return _MARKERS[tag]


@dataclass
class CameraFaults:
    freeze: bool = False
    drop: bool = False
    lose_tag: bool = False


class MjpegCamera:
    """``http://127.0.0.1:PORT/stream.mjpg`` at ``fps`` frames a second of wall time: one limb's chain
    (``theta_deg`` its angle, ``tags`` its ids), or a :class:`TagChain` over two limbs with ``theta_deg``
    each limb's angle by name."""

    def __init__(self, theta_deg: Callable[[], float] | Mapping[str, Callable[[], float]], tags: list[int] | TagChain,
                 *, fps: float = 30.0, port: int = 0, noise: float = 2.0, seed: int | None = None,
                 origin: tuple[float, float] | None = None) -> None:
        self.chain = tags if isinstance(tags, TagChain) else TagChain(tuple(tags))
        self.angles = dict(theta_deg) if isinstance(theta_deg, Mapping) else {self.chain.limbs[0]: theta_deg}
        if set(self.angles) != set(self.chain.limbs):
            raise ValueError(f"an angle for each limb of the chain {list(self.chain.limbs)}, not {sorted(self.angles)}")
        self.tags, self.fps, self.noise, self.origin = list(self.chain.tags), fps, noise, origin
        self._rng = np.random.default_rng(seed)
        self.faults = CameraFaults()
        self.frames_sent = 0
        self._frozen: bytes | None = None
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

            def do_GET(self) -> None:
                if self.path.startswith("/frame.jpg"):
                    body = outer.jpeg()
                    self.send_response(200)
                    self.send_header("Content-Type", "image/jpeg")
                    self.send_header("Content-Length", str(len(body)))
                    self.end_headers()
                    self.wfile.write(body)
                    return
                if not self.path.startswith("/stream.mjpg"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                period = 1.0 / outer.fps
                next_t = time.monotonic()
                try:
                    while not outer._stop.is_set():
                        next_t += period
                        if not outer.faults.drop:
                            body = outer.jpeg()
                            self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                             + str(len(body)).encode() + b"\r\n\r\n" + body + b"\r\n")
                            outer.frames_sent += 1
                        time.sleep(max(0.0, next_t - time.monotonic()))
                except OSError:              # the viewer went away: this stream ends, the server goes on
                    return

        self._stop = threading.Event()
        self._loop = LoopbackServer(ThreadingHTTPServer, Handler, "emulate-camera", port)
        self.port = self._loop.port

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def start(self) -> "MjpegCamera":
        self._loop.start()
        return self

    def entry(self) -> dict:
        """The rig file's camera entry: a limb's over one, the file's ``[camera]`` (its base and limbs) over two."""
        chain, out = self.chain, dict[str, object](source=self.url, tags=list(self.chain.tags))
        if len(chain.limbs) > 1:
            out |= {"base": chain.base, "limbs": list(chain.limbs)}
        return out | {"max_age_s": 0.4}

    def served(self) -> int:
        return self.frames_sent

    def where(self) -> str:
        return self.url

    def jpeg(self) -> bytes:
        import cv2

        if self.faults.freeze and self._frozen is not None:
            return self._frozen
        hide = {self.tags[-1]} if self.faults.lose_tag else set()
        frame = render_tag_chain(self.chain, {limb: angle() for limb, angle in self.angles.items()}, hide=hide,
                                 origin=self.origin)
        if self.noise:
            frame = np.clip(frame + self._rng.normal(0.0, self.noise, frame.shape), 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 90])
        self._frozen = buf.tobytes()
        return self._frozen

    def set_faults(self, **changes) -> dict:
        for key, value in changes.items():
            if not hasattr(self.faults, key):
                raise ValueError(f"unknown camera fault {key!r}")
            setattr(self.faults, key, bool(value))
        return asdict(self.faults)

    def close(self) -> None:
        self._stop.set()
        self._loop.close()
