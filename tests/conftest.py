"""Loads the hypothesis profile (tests/profiles.py) before any test module builds its settings."""

import profiles  # noqa: F401  (registers and loads the profile on import)
