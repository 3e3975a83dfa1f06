"""``torch.compile`` with a way out: used by the LiDAR march and the training loss."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch

__all__ = ["compile_or_eager"]


def compile_or_eager(fn: Callable, *, what: str, **compile_kwargs) -> Callable:
    """``torch.compile(fn, **compile_kwargs)``, but if compiling (or running the compiled code)
    fails, e.g. on a machine without a C++ toolchain for the CPU backend, it warns once, naming
    ``what``, and calls the eager ``fn`` from then on: the same maths, only slower."""
    current = [torch.compile(fn, **compile_kwargs)]

    def call(*args, **kwargs):
        try:
            return current[0](*args, **kwargs)
        except Exception as err:
            if current[0] is fn:  # the eager code failed: a real error
                raise
            warnings.warn(
                f"{what}: torch.compile failed ({err}); running eagerly",
                RuntimeWarning,
                stacklevel=2,
            )
            current[0] = fn
            return fn(*args, **kwargs)

    return call
