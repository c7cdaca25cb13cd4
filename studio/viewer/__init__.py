"""The 3D hand viewer (viser): one hand per browser session, driven by the web page.

- :class:`HandViewer` (``viewer.py``): the viser server; ``set_posture``, ``offer_posture``,
  ``show_object``, ``state``, ``url``.
- ``hand_layout.py``: the hand's scene tree from the one URDF; joint-frame orientations.
- ``client_scene.py``: one client's hand and object nodes.
- ``sessions.py``: session ids, websocket paths, posture validation, per-session state.
- ``look.py``: theme, panel, background, grid and camera of each client (the page's small
  iframe); ``framing.py``: the camera that fits the hand in a view.
- ``latest.py``: newest-wins posture hand-off; ``objects.py``: placed demo objects.
- ``viser_access.py``: the only use of viser internals; ``probe.py``: a headless client.
"""

from __future__ import annotations

from studio.viewer.errors import ViewerError as ViewerError
from studio.viewer.hand_layout import HandLayout as HandLayout
from studio.viewer.sessions import DEFAULT_SESSION as DEFAULT_SESSION
from studio.viewer.viewer import HandViewer as HandViewer
