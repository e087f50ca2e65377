"""Shared fixtures. Tests load only vgmvs' own plugins, whatever else is installed."""

import os

import pytest

os.environ.setdefault("VGMVS_DISABLE_PLUGIN_AUTOLOAD", "1")


@pytest.fixture
def registry():
    """A fresh registry built from the first-party plugins."""
    from vgmvs.plugins import build_registry

    return build_registry()
