"""Hypothesis profiles of the suite: the default run is deterministic, exploration is opt-in.

- ``default`` (what ``python3 -m pytest`` and CI run): derandomized examples (the same ones on every
  run and every machine with the same hypothesis release), no example database, no deadline and no
  too-slow health check (both depend on the machine's speed, so either could turn a run red by
  chance). A verdict of this profile is a verdict about the code.
- ``explore`` (``COAHRS_FUZZ=explore python3 -m pytest ...``): new random examples every run,
  ``COAHRS_EXPLORE_EXAMPLES`` of them per property test (default 20 000), with the example database
  under ``.hypothesis/`` so that a failure replays. Run it before saying an issue is resolved; what it
  finds becomes an explicit ``@example`` or a named test.

Tests ask for a number of examples through :func:`examples`, not ``settings(max_examples=...)``,
so that the explore profile can raise it.
"""

import os

from hypothesis import HealthCheck, settings
from hypothesis.database import DirectoryBasedExampleDatabase

EXPLORE = os.environ.get("COAHRS_FUZZ", "") == "explore"
EXPLORE_EXAMPLES = int(os.environ.get("COAHRS_EXPLORE_EXAMPLES", "20000"))

settings.register_profile("default", derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=EXPLORE_EXAMPLES,
                          database=DirectoryBasedExampleDatabase(".hypothesis/examples"), print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("explore" if EXPLORE else "default")


def examples(n, **kwargs):
    """Settings for a property test of ``n`` examples in the default profile (``EXPLORE_EXAMPLES``
    when exploring); other keyword arguments as for ``hypothesis.settings``."""
    return settings(max_examples=EXPLORE_EXAMPLES if EXPLORE else n, **kwargs)
