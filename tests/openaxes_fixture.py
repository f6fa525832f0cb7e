"""The OpenAXES reader of the bench (bench/openaxes_data.py) for the tests, loaded once, and where
the recordings are (None in a clone: ../shared is not shipped)."""

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("openaxes_data",
                                               Path(__file__).resolve().parents[1] / "bench" / "openaxes_data.py")
oa = importlib.util.module_from_spec(_spec)
sys.modules["openaxes_data"] = oa  # dataclasses look their module up there
_spec.loader.exec_module(oa)

FOLDER = oa.data_dir()
SKIP_REASON = (f"OpenAXES recordings not found in {oa.DEFAULT} (not shipped with a clone; see "
               f"bench/openaxes_data.py)")


def folder_or_skip():
    """The recordings' folder, or the test skipped with the reason."""
    if FOLDER is None:
        pytest.skip(SKIP_REASON)
    return FOLDER
