"""What gdrl's command-line apps share: a user's mistake is one line on stderr, not a traceback.

Every gdrl error that a user's input causes is a ``ValueError`` (``ConfigError``,
``CheckpointError``, ``ScenarioError``) or a missing file, and its message names the key or the
file. :func:`user_errors` prints it as ``error: <message>`` and exits with code 2. An override
that Hydra cannot compose (an unknown key, a value of the wrong type, a missing option) is given
the same form by :func:`one_line_composition_errors`, which the apps install when imported.
"""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["USER_ERRORS", "one_line_composition_errors", "user_errors"]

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


def one_line_composition_errors() -> None:
    """Hydra reports an override it cannot compose in several lines and exits with 1. This wraps
    its reporter (``hydra._internal.utils.run_and_report``: Hydra has no public hook for it) so
    that such an error is ``error: <message>; <full key>`` and exit code 2, as gdrl's own. Other
    errors, and everything with ``HYDRA_FULL_ERROR=1``, are reported by Hydra as before."""
    from hydra._internal import utils as hydra_utils
    from hydra.errors import CompactHydraException

    original = hydra_utils.run_and_report
    if getattr(original, "gdrl_one_line", False):
        return

    def run_and_report(func):
        def composed():
            try:
                return func()
            except CompactHydraException as err:
                if os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                print(f"error: {_one_line(err)}", file=sys.stderr)
                raise SystemExit(2) from None

        return original(composed)

    run_and_report.gdrl_one_line = True
    hydra_utils.run_and_report = run_and_report


def _one_line(err: Exception) -> str:
    """The first line of a composition error, with the key OmegaConf names in its cause."""
    parts = [str(err).strip().splitlines()[0]]
    cause = err.__cause__
    if cause is not None:
        lines = str(cause).strip().splitlines()
        if lines and lines[0] not in parts[0]:
            parts.append(lines[0])
        key = getattr(cause, "full_key", None)
        if key and key not in " ".join(parts):
            parts.append(f"key {key}")
    return "; ".join(parts)
