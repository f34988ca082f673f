# SPDX-License-Identifier: GPL-3.0-or-later
"""The installable extension: manifest, Blender's validator, the built zip, and a headless install.

The build and install tests download the wheels from PyPI once (cached in wheels/). They are skipped only when asked:
KAJIYA_SKIP_EXTENSION_BUILD=1 skips them outright; KAJIYA_OFFLINE=1 skips them when wheels/ lacks a wheel.
Every bpy runs in its own subprocess (one bpy per process); this process never imports bpy.
"""
import importlib.util
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD_SCRIPT = REPO / "tools" / "build_extension.py"
MODULE_NAME = "bl_ext.user_default.kajiya"

_spec = importlib.util.spec_from_file_location("kajiya_build_extension", BUILD_SCRIPT)
build_extension = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_extension)

skip_build = pytest.mark.skipif(os.environ.get("KAJIYA_SKIP_EXTENSION_BUILD") == "1",
                                reason="KAJIYA_SKIP_EXTENSION_BUILD=1")

# GPL-compatible SPDX identifiers Blender accepts for add-ons (they import bpy, which is GPL).
GPL_COMPATIBLE = {"GPL-2.0-or-later", "GPL-3.0-or-later", "GPL-3.0-only", "LGPL-2.1-or-later", "LGPL-3.0-or-later",
                  "MIT", "BSD-2-Clause", "BSD-3-Clause", "Apache-2.0", "MPL-2.0", "Zlib", "ISC", "CC0-1.0"}


@pytest.fixture(scope="module")
def manifest():
    with open(REPO / "blender_manifest.toml", "rb") as fh:
        return tomllib.load(fh)


def test_manifest_fields(manifest):
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "kajiya"
    assert manifest["type"] == "add-on"
    assert manifest["blender_version_min"] == "4.2.0"
    licenses = manifest["license"]
    assert licenses and all(lic.startswith("SPDX:") and lic[5:] in GPL_COMPATIBLE for lic in licenses), licenses
    permissions = manifest["permissions"]
    reason = permissions["files"]
    assert isinstance(reason, str) and reason.strip() and len(reason) <= 64 and not reason.endswith(".")
    assert "network" not in permissions


def test_manifest_wheels_cover_every_platform(manifest):
    names = [Path(w).name for w in manifest["wheels"]]
    assert all(w.startswith("./wheels/") for w in manifest["wheels"])
    assert not [n for n in names if n.lower().startswith("numpy")], "numpy must not be bundled: Blender ships it"
    pythons = build_extension.PYTHON_VERSIONS
    assert set(pythons) == {"3.11", "3.13"}          # Blender 4.2-5.0 and 5.1-5.3
    for platform in manifest["platforms"]:
        for python in pythons:
            tag = f"-cp{python.replace('.', '')}-"
            packages = sorted(n.split("-")[0].lower() for n in names
                              if build_extension.blender_platform(n) == platform and tag in n)
            assert packages == ["embreex", "llvmlite", "numba", "openexr"], (platform, python, names)
    assert len(names) == 4 * len(pythons) * len(manifest["platforms"])
    # numba's own requirements are llvmlite and numpy (Blender's): the pins must agree with numba's
    versions = {n.split("-")[0].lower(): n.split("-")[1] for n in names}
    assert versions["numba"] == build_extension.PACKAGES["numba"] and versions["llvmlite"].startswith("0.50.")


def test_validator_accepts_source_tree():
    # Validating a source directory checks the manifest and __init__.py; it does not need the wheels.
    script = build_extension.blender_ext_script()
    proc = subprocess.run([sys.executable, str(script), "validate", str(REPO)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout


@pytest.fixture(scope="module")
def built_zips(tmp_path_factory, manifest):
    """Build every platform's zip into a tmp dir through tools/build_extension.py (downloading wheels if needed)."""
    offline = os.environ.get("KAJIYA_OFFLINE") == "1"
    if offline:
        missing = [w for w in manifest["wheels"] if not (REPO / w).is_file()]
        if missing:
            pytest.skip(f"KAJIYA_OFFLINE=1 and wheels/ lacks {len(missing)} wheel(s)")
    out = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, str(BUILD_SCRIPT), "--output-dir", str(out)] + (["--offline"] if offline else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    stem = f"{manifest['id']}-{manifest['version']}"
    zips = {p: out / f"{stem}-{p.replace('-', '_')}.zip" for p in manifest["platforms"]}
    for path in zips.values():
        assert path.is_file(), proc.stdout
    return zips


@skip_build
def test_linux_zip_contents(built_zips, manifest):
    names = zipfile.ZipFile(built_zips["linux-x64"]).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert any(n.startswith("addon/") for n in names)
    assert any(n.startswith("engine_core/") for n in names)
    assert "engine_core/bsdfs/ggx_albedo.npz" in names        # the Multiscatter GGX tables the BSDFs load
    assert "engine_core/bsdfs/sheen_ltc.npz" in names         # the sheen's LTC table (tools/make_sheen_table.py)
    wheels = sorted(n for n in names if n.endswith(".whl"))
    expected = sorted(w[2:] for w in manifest["wheels"] if build_extension.blender_platform(w) == "linux-x64")
    assert wheels == expected
    top = {n.split("/")[0] for n in names}
    assert {w.split("-")[2] for w in wheels} == {"cp311", "cp313"}, wheels      # one zip for every Blender
    for banned in ("tests", "tools", ".venv", ".git", ".ci", "blend_scenes", "docs", "dist", "kajiya",
                   "locks", "pytest.ini"):
        assert banned not in top, banned
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]


# Runs in a fresh process: install the zip (phase "install"), or, in a second process, enable the installed
# extension with its bundled site-packages first on sys.path so the venv's own embreex cannot mask it ("reuse").
_BPY_SCRIPT = r"""
import json, os, sys
phase, arg = sys.argv[1], sys.argv[2]
if phase == "reuse":
    sys.path.insert(0, arg)
import bpy, addon_utils
module = "bl_ext.user_default.kajiya"
out = {}
if phase == "install":
    try:  # raises RuntimeError when the add-on fails to enable (its traceback goes to stdout)
        out["install"] = sorted(bpy.ops.extensions.package_install_files(
            filepath=arg, repo="user_default", enable_on_install=True))
    except RuntimeError as ex:
        out["install"] = repr(ex)
else:
    addon_utils.enable(module, default_set=True)
out["enabled"] = module in bpy.context.preferences.addons
out["engines"] = sorted(getattr(c, "bl_idname", "") for c in bpy.types.RenderEngine.__subclasses__())
try:
    bpy.context.scene.render.engine = "KAJIYA"
    out["scene_engine"] = bpy.context.scene.render.engine
except Exception as ex:
    out["scene_engine"] = repr(ex)
out["site"] = bpy.utils.user_resource(
    "EXTENSIONS", path=".local/lib/python{}.{}/site-packages".format(*sys.version_info[:2]))
for name in ("embreex", "OpenEXR", "numba", "llvmlite"):
    try:
        out[name] = __import__(name).__file__
    except Exception as ex:
        out[name] = "ImportError: " + repr(ex)
backend = sys.modules.get(module + ".addon.backend")
if backend is not None and backend._WARM["thread"] is not None:
    backend._WARM["thread"].join(120)
    out["warm_reason"], out["warm_error"] = backend._WARM["reason"], backend._WARM["error"]
kernels = sys.modules.get(module + ".engine_core.kernels")
out["kernel_cache"] = kernels and kernels._STATE.get("cache_base")    # what the add-on handed set_cache_dir
if phase == "reuse":    # the bundled LLVM compiles and runs next to bpy's (a function of its own, not cached)
    import numba
    out["njit"] = numba.njit(lambda x: 2 * x + 1)(20)
blend = os.environ.get("KAJIYA_TEST_BLEND")
if phase == "reuse" and blend:      # render with the installed extension, as `blender -b scene.blend -E KAJIYA`
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.render.engine = "KAJIYA"
    scene.kajiya.samples = 2
    scene.kajiya.backend = os.environ.get("KAJIYA_TEST_BACKEND", "AUTO")
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = os.environ["KAJIYA_TEST_OUT"]
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    import OpenEXR
    with OpenEXR.File(scene.render.filepath) as f:
        rgba = f.channels()["RGBA"].pixels
    out["render_min"], out["render_max"] = float(rgba[..., 0].min()), float(rgba[..., 0].max())
print("RESULT:" + json.dumps(out))
"""


def _run_bpy(phase, arg, user_resources, timeout=180, **extra_env):
    # KAJIYA_DISABLE_NUMBA=1 unless asked otherwise: the installed sources are new to numba's cache, so compiling the
    # kernels from them (at registration, in the background) would cost every run a cold compile; the bundled numba
    # is still imported and compiles a function of its own below, and test_installed_zip_renders_compiled (slow)
    # renders with the installed kernels
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user_resources), **{"KAJIYA_DISABLE_NUMBA": "1", **extra_env})
    proc = subprocess.run([sys.executable, "-c", _BPY_SCRIPT, phase, str(arg)], env=env,
                          capture_output=True, text=True, timeout=timeout)
    log = f"--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert proc.returncode == 0, log
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT:")]
    assert lines, log
    return json.loads(lines[-1][len("RESULT:"):]), log


@skip_build
@pytest.mark.bpy
def test_headless_install_registers_engine_with_bundled_wheels(built_zips, tmp_path):
    user_resources = tmp_path / "blender_user"
    user_resources.mkdir()
    result, log = _run_bpy("install", built_zips["linux-x64"], user_resources)
    assert result["install"] == ["FINISHED"], log
    site = Path(result["site"])
    assert (site / "embreex").is_dir(), f"bundled embreex not installed under {site}\n{log}"
    assert result["enabled"], log
    assert "KAJIYA" in result["engines"], log
    assert result["scene_engine"] == "KAJIYA", log
    assert not result["embreex"].startswith("ImportError"), log
    assert (site / "numba").is_dir() and (site / "llvmlite").is_dir(), f"numba/llvmlite not under {site}\n{log}"
    assert result["warm_error"] is None, log
    # the kernel cache is the extension's user folder (BLENDER_USER_RESOURCES/extensions/.user/<repo>/<id>/)
    assert result["kernel_cache"] == str(user_resources / "extensions" / ".user" / "user_default" / "kajiya"
                                         / "kernels"), log

    # A second process, as after a Blender restart, with the bundled wheels ahead of the venv's: it also renders
    # the furnace with the installed extension (sphere 0.8, world 1.0).
    result, log = _run_bpy("reuse", site, user_resources,
                           KAJIYA_TEST_BLEND=str(REPO / "blend_scenes" / "furnace.blend"),
                           KAJIYA_TEST_OUT=str(tmp_path / "installed_render.exr"))
    assert result["enabled"] and "KAJIYA" in result["engines"] and result["scene_engine"] == "KAJIYA", log
    assert abs(result["render_min"] - 0.8) < 1e-4 and result["render_max"] == 1.0, log
    assert result["njit"] == 41, log
    for name in ("embreex", "OpenEXR", "numba", "llvmlite"):
        assert Path(result[name]).is_relative_to(site), f"{name} came from {result[name]}, not {site}\n{log}"
    # the wheel Blender kept is the one for the running Python (the zip carries cp311 and cp313)
    py_tag = "cpython-{}{}".format(*sys.version_info[:2])
    assert [p for p in site.rglob("*.so") if py_tag in p.name], f"no {py_tag} extension module under {site}"
    assert not [p for p in site.rglob("*.so") if "cpython-3" in p.name and py_tag not in p.name]


@skip_build
@pytest.mark.bpy
@pytest.mark.slow
def test_installed_zip_renders_compiled(built_zips, tmp_path):
    """The installed extension's own numba compiles its kernels (a cold cache in its user folder) and renders the
    furnace with Backend = Compiled (an error if they do not load)."""
    user_resources = tmp_path / "blender_user"
    user_resources.mkdir()
    result, log = _run_bpy("install", built_zips["linux-x64"], user_resources)
    assert result["install"] == ["FINISHED"], log
    site = Path(result["site"])
    result, log = _run_bpy("reuse", site, user_resources, timeout=900, KAJIYA_DISABLE_NUMBA="",
                           KAJIYA_TEST_BACKEND="COMPILED",
                           KAJIYA_TEST_BLEND=str(REPO / "blend_scenes" / "furnace.blend"),
                           KAJIYA_TEST_OUT=str(tmp_path / "installed_compiled.exr"))
    assert result["warm_reason"] is None, log
    assert abs(result["render_min"] - 0.8) < 1e-4 and result["render_max"] == 1.0, log
    assert ", compiled" in log, log
    cache = user_resources / "extensions" / ".user" / "user_default" / "kajiya" / "kernels"
    assert any(cache.rglob("*.nbi")), f"no numba index under {cache}"
