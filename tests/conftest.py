"""Loads the hypothesis profile (tests/profiles.py) before any test module builds its settings."""

import profiles  # noqa: F401  (registers and loads the profile on import)


def pytest_configure(config):
    # An editable install rebuilds the C extension on import when a source changed; with xdist each
    # worker would start that build at once in the same build folder. Importing here, in the
    # controlling process before it starts the workers, builds it once.
    if not hasattr(config, "workerinput"):
        import coahrs  # noqa: F401
