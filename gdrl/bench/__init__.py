"""gdrl-bench: frozen evaluation suites, one command that scores a policy on a set of them, and
a leaderboard.

* :class:`Suite` (:mod:`gdrl.bench.suite`): a named, versioned set of episodes, stored as data
  (``gdrl/bench/suites/NAME.npz``) with its content hash; :func:`read_suite` checks a file.
* ``python -m gdrl.bench.freeze NAME``: a suite frozen from its recipe.
* ``python -m gdrl.bench (checkpoint=PATH | policy=NAME) suite=standard``: every suite of a set,
  into ``bench.json`` and ``bench.md`` (:mod:`gdrl.bench.run`).
* ``python -m gdrl.bench.board DIR...``: the leaderboard of those runs.
"""

from gdrl.bench.checks import read_suite, write_suite
from gdrl.bench.suite import Suite, SuiteError, content_hash, suite_from_pool

__all__ = ["Suite", "SuiteError", "content_hash", "read_suite", "suite_from_pool", "write_suite"]
