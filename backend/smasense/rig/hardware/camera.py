"""AprilTag (36h11) bending-angle camera: a fresh frame thread, and ``read_latest(max_age)`` for the loop.

θ is the angle from the first link of the tag chain (first two tags) to the last link (last two),
counter-clockwise as the image is viewed, times ``theta_sign``, minus ``zero_deg`` (the straight limb).
One camera may see a chain over two limbs (:class:`smasense.geometry.TagChain`: the group's tags 101-109
with the shared base 105): each frame gives both angles, and :meth:`AprilTagCamera.for_limb` is the
limb's view the rig reads.

A frame bit-identical to the one before is not news: a real sensor's frames always differ by their
noise, so repeats mean a frozen camera or pipeline, and they do not refresh the angle's age.
"""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from pydantic import Field, model_validator

from smasense.geometry import ChainError, TagChain
from smasense.rig.base import DeviceNotConnectedError
from smasense.rig.hardware.kinds import Entry, Kind, register

log = logging.getLogger(__name__)


class FrameSource(Protocol):
    repeats_are_stale: bool          # a live sensor: a bit-identical frame means frozen

    def open(self) -> None: ...
    def read(self) -> np.ndarray | None: ...
    def close(self) -> None: ...


class OpenCVSource:
    """A camera index, a video file or a stream URL, through cv2.VideoCapture; reopened (at most
    once a second) after it stops giving frames, as a network stream does when it drops."""

    REOPEN_AFTER = 10           # failed reads in a row
    repeats_are_stale = True

    def __init__(self, source: int | str) -> None:
        self.source = source
        self._cap: Any = None                   # a cv2.VideoCapture once open
        self._failed = 0
        self._next_open = 0.0
        self.reopens = 0

    def open(self) -> None:
        import cv2

        cap = self._cap = cv2.VideoCapture(self.source)
        if not cap.isOpened():
            raise DeviceNotConnectedError(f"cannot open camera {self.source!r}")

    def read(self) -> np.ndarray | None:
        if self._cap is None:
            raise DeviceNotConnectedError(f"camera {self.source!r} is not connected. Try calling connect() first")
        ok, frame = self._cap.read()
        if ok:
            self._failed = 0
            return frame
        self._failed += 1
        if self._failed >= self.REOPEN_AFTER and time.monotonic() >= self._next_open:
            self._next_open = time.monotonic() + 1.0
            self._cap.release()
            try:
                self.open()
                self.reopens += 1
            except DeviceNotConnectedError as exc:    # still absent: tried again in a second, the frames stay None
                log.debug("camera reopen failed: %s", exc)
        return None

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()


class ImageSource:
    """Frames from image files (tests, offline checks); cycles through them."""

    repeats_are_stale = False

    def __init__(self, paths: list[str], period_s: float = 1 / 30) -> None:
        import cv2

        self._frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
        if any(f is None for f in self._frames):
            raise DeviceNotConnectedError(f"cannot read images {paths}")
        self._k, self._period = 0, period_s

    def open(self) -> None:
        pass

    def read(self) -> np.ndarray | None:
        time.sleep(self._period)
        frame = self._frames[self._k % len(self._frames)]
        self._k += 1
        return frame

    def close(self) -> None:
        pass


def tag_centres(image: np.ndarray) -> dict[int, tuple[float, float]]:
    """Centres (px) of the AprilTag 36h11 markers detected in a frame."""
    import cv2

    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    detector = _detector()
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return {}
    centres = (c.reshape(4, 2).mean(axis=0) for c in corners)
    return {int(i): (float(x), float(y)) for i, (x, y) in zip(ids.ravel(), centres)}


_DETECTOR = None


def _detector():
    global _DETECTOR
    if _DETECTOR is None:
        import cv2

        d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        _DETECTOR = cv2.aruco.ArucoDetector(d, cv2.aruco.DetectorParameters())
    return _DETECTOR


class AprilTagCamera:
    """One camera and the tag chain it reads: ``tags`` (one limb's ids, base to tip) or a :class:`TagChain`
    over one or two limbs; ``max_age_s`` the oldest angle it gives (a stale pose is no pose). ``device`` is the
    camera itself (a :class:`CameraView` shares it)."""

    def __init__(self, source: FrameSource, tags: "list[int] | TagChain", *, theta_sign: int = 1,
                 zero_deg: float = 0.0, max_age_s: float = 0.2) -> None:
        chain = tags if isinstance(tags, TagChain) else TagChain(tuple(tags))
        if len(chain.tags) < 3:
            raise ValueError("give at least three tag ids along the limb")
        self.source, self.chain, self.theta_sign, self.zero_deg = source, chain, theta_sign, zero_deg
        self.max_age_s = max_age_s
        self.tags = list(chain.tags)
        self._latest: dict[str, tuple[float, float]] = {}   # per limb: (monotonic time, theta)
        self.frames = self.lost = self.repeats = 0
        self.lost_by_limb = dict.fromkeys(chain.limbs, 0)  # frames without every tag of this limb
        self.read_errors = 0                  # reads that raised (the source is down)
        self._last_digest: bytes | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.device = self

    def start(self) -> "AprilTagCamera":
        """Open the source and start the frame thread (the rig's ``connect()`` step)."""
        self.source.open()
        self._thread = threading.Thread(target=self._run, name="smasense-camera", daemon=True)
        self._thread.start()
        return self

    def angles(self, image: np.ndarray) -> dict[str, float | None]:
        """Every limb's angle in one frame (None where its tags are not all seen)."""
        return {limb: None if theta is None else self.theta_sign * theta - self.zero_deg
                for limb, theta in self.chain.angles(tag_centres(image)).items()}

    def angle(self, image: np.ndarray) -> float | None:
        """The first limb's angle (a camera of one limb: its only one)."""
        return self.angles(image)[self.chain.limbs[0]]

    def read_latest(self, max_age_s: float | None = None, limb: str | None = None) -> float | None:
        """The newest angle of ``limb`` (default: the first) if it is younger than ``max_age_s`` (default: the
        camera's own), else None (a stale pose is no pose)."""
        latest = self._latest.get(self.chain.limbs[0] if limb is None else limb)
        age = self.max_age_s if max_age_s is None else max_age_s
        if latest is None or time.monotonic() - latest[0] > age:
            return None
        return latest[1]

    def for_limb(self, limb: str) -> "CameraView":
        if limb not in self.chain.limbs:
            raise ValueError(f"limb {limb!r} is not on this camera's chain {list(self.chain.limbs)}")
        return CameraView(self, limb)

    def _run(self) -> None:
        down_since: float | None = None       # a source that raises is logged once when it goes, once when back
        while not self._stop.is_set():
            try:
                frame = self.source.read()
            except Exception as exc:           # noqa: BLE001 - any source failure is a lost frame, counted
                self.read_errors += 1
                if down_since is None:
                    down_since = time.monotonic()
                    log.warning("camera source %r failed (%s: %s); retrying, further failures are counted",
                                getattr(self.source, "source", self.source), type(exc).__name__, exc,
                                exc_info=True)
                self.lost += 1
                self._stop.wait(0.1)           # a source that is down is not polled at full speed
                continue
            if down_since is not None:
                log.warning("camera source back after %.1f s (%d failed reads so far)",
                            time.monotonic() - down_since, self.read_errors)
                down_since = None
            if frame is None:
                self.lost += 1
                time.sleep(0.01)
                continue
            self.frames += 1
            digest = hashlib.blake2b(np.ascontiguousarray(frame).data, digest_size=16).digest()
            if digest == self._last_digest and self.source.repeats_are_stale:
                self.repeats += 1
                continue
            self._last_digest = digest
            now, seen = time.monotonic(), 0
            for limb, theta in self.angles(frame).items():
                if theta is None:
                    self.lost_by_limb[limb] += 1
                else:
                    self._latest[limb] = (now, theta)
                    seen += 1
            if not seen:
                self.lost += 1

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self.source.close()


class CameraView:
    """One limb's angle from a camera that may see several (the rig reads each limb through its view; the
    camera is started and closed once, as ``device``)."""

    def __init__(self, camera: AprilTagCamera, limb: str) -> None:
        self.device, self.limb = camera, limb
        self.tags = list(camera.chain.segments()[limb])

    def read_latest(self, max_age_s: float | None = None) -> float | None:
        return self.device.read_latest(max_age_s, self.limb)


def devices(instruments) -> list[Any]:
    """The distinct instruments behind some instruments and views (each started and closed once: one camera
    behind two limbs' views); an instrument with no ``device`` is its own."""
    out: dict[int, Any] = {}
    for inst in instruments:
        device = getattr(inst, "device", inst)
        out.setdefault(id(device), device)
    return list(out.values())


# --- the rig file's camera (rig/hardware/kinds.py) ---------------------------------------------------------------
APRILTAG_36H11_IDS = 587          # the family's ids are 0..586


class CameraSpec(Entry):
    source: int | str = Field(0, description="a camera index (0, 1, ...), a video file or a stream URL")
    images: list[str] | None = Field(None, description="image files instead of a camera (offline checks)")
    tags: list[int] = Field(..., min_length=3, max_length=64)
    theta_sign: int = Field(1, description="1 or -1")
    zero_deg: float = Field(0.0, ge=-360, le=360)
    max_age_s: float = Field(0.2, gt=0, le=5)
    base: int | None = Field(None, description="the tag two limbs share, on a chain over both")
    limbs: list[str] | None = Field(None, min_length=1, max_length=2,
                                    description="the limbs the chain spans, in its order (a top-level [camera] "
                                    "beside [[limbs]])")

    def address(self) -> tuple[str, str] | None:
        return None if self.images else ("open one camera", str(self.source))

    def chain(self, limbs: list[str] | None = None) -> TagChain:
        """The chain this camera reads, over ``limbs`` (default: its own ``limbs``, or one unnamed limb)."""
        names = limbs or self.limbs or [""]
        try:
            return TagChain(tuple(self.tags), tuple(names), base=self.base)
        except ChainError as exc:
            raise ValueError(str(exc)) from None

    @model_validator(mode="after")
    def _sense(self) -> "CameraSpec":
        if isinstance(self.source, int) and self.source < 0:
            raise ValueError(f"camera source {self.source}: a camera index is 0 or more")
        if isinstance(self.source, str) and not self.source.strip():
            raise ValueError("camera source: an empty name")
        if self.theta_sign not in (1, -1):
            raise ValueError(f"theta_sign {self.theta_sign}: 1 or -1 (0 would hold theta at 0)")
        if len(set(self.tags)) != len(self.tags):
            raise ValueError(f"tags {self.tags}: each tag once, in order along the limb")
        if any(not 0 <= t < APRILTAG_36H11_IDS for t in self.tags):
            raise ValueError(f"tags {self.tags}: AprilTag 36h11 ids are 0..{APRILTAG_36H11_IDS - 1}")
        if self.limbs is not None:        # else the chain's limbs are the file's (RigParts.cameras)
            self.chain()
        return self


def build_camera(entry: CameraSpec, base_dir: Path, label: str = "") -> AprilTagCamera:
    """The camera of ``entry``, reading its chain (over the limbs it names: :meth:`CameraSpec.chain`)."""
    source = (ImageSource([str(base_dir / p) for p in entry.images]) if entry.images
              else OpenCVSource(entry.source))
    return AprilTagCamera(source, entry.chain(), theta_sign=entry.theta_sign, zero_deg=entry.zero_deg,
                          max_age_s=entry.max_age_s)


register(Kind("camera", "limb", CameraSpec, "smasense.rig.hardware.camera:build_camera",
              "smasense.emulate.stand_ins:cameras",
              "an AprilTag 36h11 chain on a camera: a limb's, or one over two limbs", slot="cameras"))
