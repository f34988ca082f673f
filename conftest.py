"""Collect tests/ without importing the repository root: it is the extension package and would pull in bpy."""
import pytest


def pytest_collect_directory(path, parent):
    if path == parent.config.rootpath:
        return pytest.Dir.from_parent(parent, path=path)
    return None
