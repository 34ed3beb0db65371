"""A deliberately upward import, for tests/test_architecture.py only (never part of lcil).

Copied into the simulator of a scratch copy of the package, it makes the simulator depend
on the report; the layer contract in pyproject.toml must reject that.
"""

import lcil.report  # noqa: F401
