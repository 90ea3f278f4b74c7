"""Shared pytest fixtures. Keep small; others add fixtures below."""

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def testbank() -> Path:
    """The CONTACT profile test bank folder (contains ``profiles/``), or skip.

    ``$CROSSGAUGE_TESTBANK`` wins; else ``<repo>/../shared/data/contact-testbank``.
    """
    env = os.environ.get("CROSSGAUGE_TESTBANK")
    root = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data" / "contact-testbank"
    if not (root / "profiles").is_dir():
        pytest.skip(f"CONTACT test bank not found at {root} (set CROSSGAUGE_TESTBANK)")
    return root
