"""latent-tamp: task and motion planning with learned relational predicates."""

import os as _os
import sys as _sys

__version__ = "0.1.0"


def _import_pybullet_quietly() -> None:
    # pybullet's C extension writes its build date to fd 2 on import; keep CLI output clean.
    if "pybullet" in _sys.modules:
        return
    try:
        _sys.stderr.flush()
        saved = _os.dup(2)
    except (OSError, ValueError, AttributeError):
        import pybullet  # noqa: F401
        return
    try:
        devnull = _os.open(_os.devnull, _os.O_WRONLY)
        _os.dup2(devnull, 2)
        _os.close(devnull)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_import_pybullet_quietly()
