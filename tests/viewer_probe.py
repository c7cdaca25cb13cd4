"""A headless viser client for tests and benchmarks (what a browser tab's viewer does).

:func:`connect_probe` opens a websocket to a viser server on ``/studio/<session>`` with
viser's version subprotocol and sends one camera message: viser registers a client (and
:class:`~studio.viewer.HandViewer` builds its hand) only after the first camera message.
:func:`decode_window` reads viser's server-to-client frames (16-byte header, zstd msgpack,
raw buffers) into message dicts, e.g. ``{"type": "SetOrientationMessage", "name", "wxyz"}``.
"""

from __future__ import annotations

from typing import Any

import msgspec.msgpack
import zstandard

_CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (0.4, 0.2, 0.22),
    "fov": 0.87,
    "near": 0.005,
    "far": 20.0,
    "image_height": 480,
    "image_width": 640,
    "look_at": (0.02, 0.0, 0.09),
    "up_direction": (0.0, 0.0, 1.0),
}


def subprotocol() -> str:
    """The subprotocol a viser client of the installed viser version offers."""
    import viser

    return f"viser-v{viser.__version__}"


def camera_message(image_size: tuple[int, int] = (640, 480)) -> bytes:
    """One msgpack ViewerCameraMessage, as a browser sends after connecting, for a canvas
    of ``image_size`` (width, height) pixels."""
    width, height = image_size
    return msgspec.msgpack.encode({**_CAMERA, "image_width": width, "image_height": height})


def connect_probe(
    port: int,
    session: str | None = None,
    host: str = "127.0.0.1",
    image_size: tuple[int, int] = (640, 480),
    origin: str | None = None,
) -> Any:
    """A synchronous websocket client registered with viser as a viewer client.

    Args:
        port: the viser port.
        session: the session path ``/studio/<session>``; None connects on ``/``.
        host: the viser host.
        image_size: the canvas (width, height) [px] its camera message reports.
        origin: an ``Origin`` header to send (a browser page's origin), or None.

    Returns:
        A ``websockets.sync.client.ClientConnection`` (close it when done).
    """
    from websockets.sync.client import connect

    path = "/" if session is None else f"/studio/{session}"
    ws = connect(
        f"ws://{host}:{port}{path}",
        subprotocols=[subprotocol()],  # type: ignore[list-item]
        compression=None,
        max_size=None,
        open_timeout=5,
        additional_headers=None if origin is None else {"Origin": origin},
    )
    ws.send(camera_message(image_size))
    return ws


def decode_window(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one viser server frame (binary buffers are not resolved)."""
    size = int.from_bytes(frame[:8], "little")
    packed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + packed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])
