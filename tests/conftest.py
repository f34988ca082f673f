"""Shared fixtures. Core tests use plain NumPy scenes; add-on tests run through the bpy module in this process
(one bpy per process), with the repository loaded as the extension by tools/addon_loader.py."""
import json
import pathlib
import sys

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
SCENES = REPO / "blend_scenes"
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "core"))


@pytest.fixture(scope="session")
def kajiya():
    """The extension, imported from this repository and registered in this process's bpy."""
    import addon_loader
    return addon_loader.register("kajiya")


@pytest.fixture
def open_scene(kajiya):
    """Open blend_scenes/<name>.blend; returns (bpy scene, sidecar dict)."""
    import bpy

    def _open(name):
        bpy.ops.wm.open_mainfile(filepath=str(SCENES / f"{name}.blend"))
        with open(SCENES / f"{name}.json") as fh:
            return bpy.context.scene, json.load(fh)
    return _open
