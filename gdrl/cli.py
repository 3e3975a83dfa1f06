"""What gdrl's command-line apps share: a user's mistake is one line on stderr, not a traceback.

Every gdrl error that a user's input causes is a ``ValueError`` (``ConfigError``,
``CheckpointError``, ``ScenarioError``) or a missing file, and its message names the key or the
file. :func:`user_errors` prints it as ``error: <message>`` and exits with code 2.
"""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["USER_ERRORS", "user_errors"]

USER_ERRORS = (ValueError, FileNotFoundError)


def _multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
    except ImportError:  # pragma: no cover - hydra-core is a dependency
        return False


@contextlib.contextmanager
def user_errors():
    """Inside an app's main: a :data:`USER_ERRORS` error becomes ``error: <message>`` on stderr
    and exit code 2. The traceback stays with ``HYDRA_FULL_ERROR=1``, and in a multirun, where
    the error is the job's and the other jobs go on (Hydra logs it and the sweep exits non-zero).
    """
    try:
        yield
    except USER_ERRORS as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1" or _multirun():
            raise
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
