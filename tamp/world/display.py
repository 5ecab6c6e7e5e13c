"""Whether pybullet's GUI can open: the X display in ``$DISPLAY`` is asked before pybullet waits on it."""

from __future__ import annotations

import os


def check_display(timeout_s: float = 1.0) -> None:
    """Raise RuntimeError, at once, unless the X display in ``$DISPLAY`` accepts a connection (pybullet's GUI would
    otherwise wait on a stale one)."""
    import re
    import socket

    display = os.environ.get("DISPLAY", "")
    if not display:
        raise RuntimeError("--gui needs a display, but DISPLAY is not set")
    m = re.fullmatch(r"(?P<host>[^:]*):(?P<num>\d+)(\.\d+)?", display)
    if m is None:
        raise RuntimeError(f"--gui: DISPLAY={display!r} is not a display name (HOST:N)")
    host, num = m.group("host"), int(m.group("num"))
    try:
        if host in ("", "unix", "localhost") and os.path.exists(f"/tmp/.X11-unix/X{num}"):
            conn = socket.socket(socket.AF_UNIX)
            conn.settimeout(timeout_s)
            conn.connect(f"/tmp/.X11-unix/X{num}")
        else:
            conn = socket.create_connection((host or "localhost", 6000 + num), timeout=timeout_s)
        with conn:  # the X11 connection setup: a live server answers it at once (success, failure or "authenticate")
            conn.sendall(b"l\x00\x0b\x00\x00\x00\x00\x00\x00\x00\x00\x00")
            first = conn.recv(1)
            if not first:
                raise OSError("the server closed the connection")
            if first[0] not in (0, 1, 2):  # X11 answers Failed, Success or Authenticate
                raise OSError(f"no X server answers there (got {first!r})")
    except socket.timeout:
        raise RuntimeError(f"--gui: the display {display} does not answer (a stale DISPLAY?); run without --gui, or fix DISPLAY") from None
    except OSError as exc:
        raise RuntimeError(f"--gui: cannot open display {display} ({exc.strerror or exc}); run without --gui, or fix DISPLAY") from None
