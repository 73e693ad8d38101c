"""An external SAA computer for saa-hil, in Python (docs/saa-protocol.md).

The simulator connects to you; you answer every capture with detections::

    from saa_client import Server, Detection

    with Server("127.0.0.1", 7100, name="my-detector") as server:
        session = server.accept()          # one run
        for capture in session.captures():
            found = {}
            for camera, image in capture.frames.items():   # image: (h, w) uint8
                found[camera] = [Detection(centroid_px=(x, y), box_px=(x0, y0, x1, y1))]
            session.send_detections(capture.seq, found)

Detections go through saa-hil's own trackers, intruder filters and avoidance
decision; the run is scored against the truth as with the built-in chain.
"""

from __future__ import annotations

import json
import mmap
import os
import socket
import struct
import threading
from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

PROTOCOL_VERSION = 1
MAX_HEADER_BYTES = 1 << 20

__all__ = ["Camera", "Capture", "Detection", "Estimate", "ProtocolError", "Server", "Session", "PROTOCOL_VERSION"]


class ProtocolError(Exception):
    """The simulator sent something this client cannot read."""


@dataclass(frozen=True)
class Camera:
    """One camera of the rig: pinhole intrinsics (OpenCV conventions) and mount."""

    id: int
    name: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    #: body <- camera rotation (3x3); camera axes: x right, y down, z forward.
    body_from_cam: np.ndarray


@dataclass
class Capture:
    """One capture: every camera's frame and the own estimate at that instant."""

    seq: int
    t_s: float
    #: camera id -> (height, width) uint8 array (gray8), or (height, width, 3) RGB (rgb8).
    frames: Dict[int, np.ndarray]
    #: NED <- body of the SAA computer's own estimate (3x3), or None before it is ready.
    ned_from_body: Optional[np.ndarray]
    #: Height above the ground of the own estimate, m, or None.
    height_agl_m: Optional[float]
    #: The own sensor samples since the previous capture, in order: dicts with
    #: "kind" (imu, mag, baro, pitot, gps) and the fields of docs/saa-protocol.md.
    sensors: List[dict] = field(default_factory=list)
    #: saa-hil's intruder estimates as of the last capture that took effect.
    estimates: List["Estimate"] = field(default_factory=list)


@dataclass
class Estimate:
    """One of saa-hil's intruder estimates, relative to the own aircraft (NED)."""

    id: int
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    #: Covariance of (position, velocity), 6x6.
    covariance: np.ndarray
    #: Updated by a measurement just now (else coasting).
    measured: bool


@dataclass
class Detection:
    """An object in one frame, in pixels (pixel centres at integers)."""

    centroid_px: Tuple[float, float]
    #: Inclusive box (x0, y0, x1, y1).
    box_px: Tuple[float, float, float, float]
    #: Left and right wingtip, if known; else the box's width across the centroid.
    wingtips_px: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None
    score: float = 1.0

    def to_json(self) -> dict:
        d = {"centroid_px": list(map(float, self.centroid_px)), "box_px": list(map(float, self.box_px)),
             "score": float(self.score)}
        if self.wingtips_px is not None:
            d["wingtips_px"] = [list(map(float, p)) for p in self.wingtips_px]
        return d


_JPEG_DECODER = None


def _jpeg_decoder():
    """A JPEG decoder: OpenCV's or Pillow's, whichever is installed (found once)."""
    global _JPEG_DECODER
    if _JPEG_DECODER is None:
        _JPEG_DECODER = _find_jpeg_decoder()
    return _JPEG_DECODER


def _find_jpeg_decoder():
    try:
        import cv2

        def decode(data: np.ndarray, colour: bool) -> np.ndarray:
            img = cv2.imdecode(data, cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
            return img[:, :, ::-1] if colour else img  # OpenCV decodes to BGR
        return decode
    except ImportError:
        pass
    try:
        import io

        from PIL import Image

        def decode(data: np.ndarray, colour: bool) -> np.ndarray:
            return np.asarray(Image.open(io.BytesIO(data.tobytes())).convert("RGB" if colour else "L"))
        return decode
    except ImportError:
        raise ProtocolError("JPEG frames need opencv-python or Pillow installed") from None


def _frame(f: dict, payload) -> np.ndarray:
    """One frame of a capture: (h, w) uint8 for gray8, (h, w, 3) RGB for rgb8."""
    fmt, start, n = f.get("format"), f["offset"], f["len"]
    if fmt not in ("gray8", "rgb8"):
        raise ProtocolError(f"pixel format {fmt!r}: this client reads gray8 and rgb8")
    data = np.frombuffer(payload, np.uint8, n, start)
    colour = fmt == "rgb8"
    if f.get("compression", "none") == "jpeg":
        img = _jpeg_decoder()(data, colour)
    else:
        img = data.reshape((f["height"], f["width"], 3) if colour else (f["height"], f["width"]))
    if img.shape[:2] != (f["height"], f["width"]):
        raise ProtocolError(f"camera {f['camera']}: a {img.shape} frame where {f['height']}x{f['width']} was said")
    return img


def _read_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(min(n - len(buf), 1 << 20))
        if not chunk:
            raise EOFError("the simulator closed the connection")
        buf += chunk
    return bytes(buf)


def read_message(sock: socket.socket) -> Tuple[dict, bytes]:
    """One message: (header, payload)."""
    (n,) = struct.unpack("<I", _read_exact(sock, 4))
    if n > MAX_HEADER_BYTES:
        raise ProtocolError(f"a header of {n} bytes: the stream is out of step")
    header = json.loads(_read_exact(sock, n))
    if not isinstance(header, dict):
        raise ProtocolError("the header is not a JSON object")
    payload = _read_exact(sock, int(header.get("payload_len", 0)))
    return header, payload


def write_message(sock: socket.socket, header: dict, payload: bytes = b"") -> None:
    text = json.dumps(header, separators=(",", ":")).encode()
    sock.sendall(struct.pack("<I", len(text)) + text + payload)


class Session:
    """One run of the simulator on one connection.

    With ``frames="shm"`` (the simulator on this machine) the frames are
    read-only NumPy views of the simulator's shared frame region: valid until
    the capture is answered (copy what you keep longer)."""

    def __init__(self, sock: socket.socket, name: str, frames: str = "inline", returns: str = "detections",
                 pixel_format: str = "gray8", compression: str = "none", jpeg_quality: int = 90):
        if frames not in ("inline", "shm"):
            raise ValueError(f"frames={frames!r}: 'inline' or 'shm'")
        if pixel_format not in ("gray8", "rgb8"):
            raise ValueError(f"pixel_format={pixel_format!r}: 'gray8' or 'rgb8'")
        if compression not in ("none", "jpeg"):
            raise ValueError(f"compression={compression!r}: 'none' or 'jpeg'")
        if compression == "jpeg":
            _jpeg_decoder()  # fail now, not at the first frame
        if returns not in ("detections", "estimates", "guidance"):
            raise ValueError(f"returns={returns!r}: 'detections', 'estimates' or 'guidance'")
        self.sock = sock
        self._region: Optional[Tuple[str, mmap.mmap]] = None
        hello, _ = read_message(sock)
        if hello.get("type") != "hello":
            raise ProtocolError(f"the first message is {hello.get('type')!r}, not a hello")
        if hello.get("version") != PROTOCOL_VERSION:
            raise ProtocolError(f"the simulator speaks version {hello.get('version')}, this client {PROTOCOL_VERSION}")
        self.hello = hello
        self.run = hello.get("run", {})
        self.cameras: List[Camera] = [
            Camera(c["id"], c["name"], c["width"], c["height"], c["fx"], c["fy"], c["cx"], c["cy"],
                   np.array(c["body_from_cam"], dtype=float))
            for c in hello["cameras"]
        ]
        if "shm" not in hello.get("frame_transports", []):
            frames = "inline"
        self.frames = frames
        self.returns = returns
        self.encoding = dict(pixel_format=pixel_format, compression=compression, jpeg_quality=jpeg_quality)
        write_message(sock, {"type": "hello", "version": PROTOCOL_VERSION, "name": name, "returns": returns,
                             "frames": frames, "pixel_format": pixel_format, "compression": compression,
                             "jpeg_quality": int(jpeg_quality)})

    def _shared(self, shm: dict):
        """The simulator's frame region, mapped once (read-only)."""
        path, n = shm["path"], int(shm["len"])
        if self._region is None or self._region[0] != path:
            fd = os.open(path, os.O_RDONLY)
            try:
                self._region = (path, mmap.mmap(fd, n, access=mmap.ACCESS_READ))
            finally:
                os.close(fd)
        return self._region[1]

    def captures(self) -> Iterator[Capture]:
        """Every capture until the simulator says bye or closes the connection."""
        while True:
            try:
                header, payload = read_message(self.sock)
            except EOFError:
                return
            kind = header.get("type")
            if kind == "bye":
                return
            if kind != "capture":
                raise ProtocolError(f"unexpected message {kind!r}")
            frames = {}
            if "shm" in header:
                payload = self._shared(header["shm"])
            for f in header["frames"]:
                frames[f["camera"]] = _frame(f, payload)
            own = header.get("own") or {}
            r = own.get("ned_from_body")
            estimates = [Estimate(e["id"], np.array(e["position_ned_m"], dtype=float),
                                  np.array(e["velocity_ned_mps"], dtype=float), np.array(e["covariance"], dtype=float),
                                  bool(e["measured"])) for e in header.get("estimates", [])]
            yield Capture(header["seq"], header["t_s"], frames, None if r is None else np.array(r, dtype=float),
                          own.get("height_agl_m"), list(header.get("sensors", [])), estimates)

    def send_detections(self, seq: int, detections: Dict[int, Sequence[Detection]]) -> None:
        """The answer to capture `seq`: per camera id, its detections (cameras left out: none)."""
        cams = [{"camera": int(k), "detections": [d.to_json() for d in v]} for k, v in detections.items()]
        write_message(self.sock, {"type": "detections", "seq": int(seq), "cameras": cams})

    def send_estimates(self, seq: int, estimates: Sequence["Estimate"]) -> None:
        """The answer to capture `seq` of a computer that estimates (``returns="estimates"``):
        each intruder's position and velocity relative to the own aircraft (NED) and
        their 6x6 covariance; saa-hil's risk and avoidance decide on them."""
        out = [{"id": int(e.id), "position_ned_m": [float(x) for x in e.position_ned_m],
                "velocity_ned_mps": [float(x) for x in e.velocity_ned_mps],
                "covariance": [[float(x) for x in row] for row in np.asarray(e.covariance)],
                "measured": bool(e.measured)} for e in estimates]
        write_message(self.sock, {"type": "estimates", "seq": int(seq), "estimates": out})

    def send_guidance(self, seq: int, status: str, course_rad: Optional[float] = None,
                      altitude_m: Optional[float] = None, airspeed_mps: Optional[float] = None) -> None:
        """The answer to capture `seq` of a computer that decides (``returns="guidance"``):
        `status` "clear", "traffic" or "avoiding", and the guidance to fly (course over
        ground, true, rad; pressure altitude, m; calibrated airspeed, m/s; None: keep).
        All three None: no guidance (the flight controller flies its mission)."""
        g = {"course_rad": course_rad, "altitude_m": altitude_m, "airspeed_mps": airspeed_mps}
        guidance = None if all(v is None for v in g.values()) else {k: (None if v is None else float(v)) for k, v in g.items()}
        write_message(self.sock, {"type": "guidance", "seq": int(seq), "status": status, "guidance": guidance})

    def close(self) -> None:
        if self._region is not None:
            try:
                self._region[1].close()
            except BufferError:
                pass  # frames still referenced: the mapping goes with them
        self.sock.close()


class Server:
    """Listens for the simulator (`saa-sim run ... --saa external:HOST:PORT`)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, name: str = "python-client",
                 unix_path: Optional[str] = None, frames: str = "inline", returns: str = "detections",
                 pixel_format: str = "gray8", compression: str = "none", jpeg_quality: int = 90):
        """TCP on host:port, or a Unix socket at `unix_path` (`--saa external:unix:PATH`).
        `frames`: "inline" (in each capture message) or "shm" (the simulator's
        shared-memory frame region; the simulator on this machine). `returns`:
        "detections" (saa-hil's trackers, filters and avoidance do the rest),
        "estimates" (your intruder estimates; saa-hil's risk and avoidance decide)
        or "guidance" (you decide; the captures carry saa-hil's estimates).
        `pixel_format`: "gray8", or "rgb8" for colour cameras' frames in colour
        (``[camera] color = "rgb"``; grey cameras still send gray8).
        `compression`: "none" or "jpeg" (slow links; needs OpenCV or Pillow)."""
        self.name = name
        self.frames = frames
        self.returns = returns
        self.encoding = dict(pixel_format=pixel_format, compression=compression, jpeg_quality=jpeg_quality)
        self.unix_path = unix_path
        if unix_path is None:
            self.sock = socket.create_server((host, port))
        else:
            self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self.sock.bind(unix_path)
            self.sock.listen(1)

    @property
    def address(self) -> str:
        """What `--saa external:` takes."""
        if self.unix_path is not None:
            return f"unix:{self.unix_path}"
        host, port = self.sock.getsockname()[:2]
        return f"{host}:{port}"

    def serve(self, fly, sessions: int = 1) -> None:
        """Prints ``listening on ADDR``, then `sessions` runs (0: until stopped), each
        session handed to ``fly(session)`` on its own thread (a suite's ``--jobs``
        runs connect at once); returns when they are done."""
        print(f"listening on {self.address}", flush=True)
        threads = []
        while sessions == 0 or len(threads) < sessions:
            t = threading.Thread(target=fly, args=(self.accept(),))
            t.start()
            threads.append(t)
        for t in threads:
            t.join()

    def accept(self) -> Session:
        conn, _ = self.sock.accept()
        if self.unix_path is None:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return Session(conn, self.name, self.frames, self.returns, **self.encoding)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "Server":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
