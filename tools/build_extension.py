# SPDX-License-Identifier: GPL-3.0-or-later
"""Build Kajiya's installable Blender extension zip(s): ``./kajiya build [--no-split] [--offline] [--output-dir D]``.

Steps, each stopping the build with a non-zero exit and a message on failure:

1. Download the bundled wheels (embreex, OpenEXR, and numba with llvmlite for the compiled backend) unmodified
   from PyPI into ``<repo>/wheels/`` with ``pip download --only-binary=:all: --no-deps``, once per platform and
   Python: CPython 3.11 (Blender 4.2 to 5.0) and 3.13 (5.1 and later). One zip carries both; Blender's installer
   keeps only the wheels whose Python and platform tags match the running Blender (its validator does not look at
   the Python tag, so only an install proves a zip loads: tests/addon/test_extension_package.py installs it). A
   wheel already there is not fetched again; ``--offline`` never touches the network. numpy is not bundled: Blender
   ships it (numba 0.68.1 requires only llvmlite 0.50.x and numpy 1.22-2.5, which covers the numpy of every Blender
   line from 4.2 to 5.3). pip finds macosx_12_0_arm64 wheels for numba and llvmlite, win_amd64 and
   manylinux_2_27/2_28 x86_64 ones.
2. Check that the manifest's ``wheels = [...]`` and ``wheels/`` hold exactly the same files.
3. Validate the source tree with Blender's own ``blender_ext.py validate`` (from the bpy wheel, plain Python).
4. ``blender_ext.py build --split-platforms`` (one zip per manifest platform, each with only its wheels; ``--no-split``
   makes one zip holding every wheel) into ``<repo>/dist/``; the builder names them
   ``kajiya-<version>-<platform with "_">.zip``, e.g. ``kajiya-0.1.0-linux_x64.zip``.
5. Validate every built zip and print its path and size.

``--download-only`` stops after step 2 (the tests use it to fetch the wheels).
"""
from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
WHEELS_DIR = REPO / "wheels"
PYTHON_VERSIONS = ("3.11", "3.13")  # Blender 4.2-5.0 embed 3.11; 5.1-5.3 embed 3.13
# normalised wheel name -> pinned version (numba and llvmlite: the versions of locks/blender-*.lock)
PACKAGES = {"embreex": "4.4.0.post1", "openexr": "3.5.3", "numba": "0.68.1", "llvmlite": "0.50.0"}
# Blender platform -> the platform tag pip is asked for (pip also accepts older compatible tags).
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_13_0_arm64",
}


class BuildError(Exception):
    pass


def blender_platform(wheel_name: str) -> str | None:
    """The Blender platform a wheel file is for (its last dash-separated field is the platform tag set)."""
    tags = Path(wheel_name).stem.split("-")[-1].split(".")
    for tag in tags:
        if tag.startswith("manylinux") and tag.endswith("x86_64"):
            return "linux-x64"
        if tag == "win_amd64":
            return "windows-x64"
        if tag.startswith("macosx") and tag.endswith(("arm64", "universal2")):
            return "macos-arm64"
    return None


def cached_wheel(package: str, version: str, platform: str, python: str) -> Path | None:
    prefix = f"{package}-{version}-cp{python.replace('.', '')}-"
    for path in sorted(WHEELS_DIR.glob("*.whl")):
        if path.name.lower().startswith(prefix) and blender_platform(path.name) == platform:
            return path
    return None


def download_wheels(offline: bool) -> None:
    WHEELS_DIR.mkdir(exist_ok=True)
    for python in PYTHON_VERSIONS:
        for platform, tag in PLATFORMS.items():
            for package, version in PACKAGES.items():
                if cached_wheel(package, version, platform, python):
                    continue
                what = f"{package}=={version} for {platform} ({tag}), Python {python}"
                if offline:
                    raise BuildError(f"--offline: no cached wheel for {what} in {WHEELS_DIR}")
                print(f"downloading {what}", flush=True)
                cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                       "--only-binary=:all:", "--no-deps", "--implementation", "cp",
                       "--python-version", python, "--platform", tag,
                       "-d", str(WHEELS_DIR), f"{package}=={version}"]
                if subprocess.run(cmd).returncode != 0:
                    raise BuildError(f"pip download failed for {what}")
                if not cached_wheel(package, version, platform, python):
                    raise BuildError(f"pip downloaded no wheel for {what}")


def check_manifest_wheels(manifest: dict) -> None:
    listed = {Path(w).name for w in manifest.get("wheels", [])}
    present = {p.name for p in WHEELS_DIR.glob("*.whl")}
    errors = [f"listed in blender_manifest.toml but missing from wheels/: {n}" for n in sorted(listed - present)]
    errors += [f"in wheels/ but not listed in blender_manifest.toml (list it or delete it): {n}"
               for n in sorted(present - listed)]
    if errors:
        raise BuildError("wheel list mismatch:\n  " + "\n  ".join(errors))


def blender_ext_script() -> Path:
    """Blender's extension CLI inside the installed bpy wheel (found without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("the bpy module is not installed in this Python (run through ./kajiya build)")
    for location in spec.submodule_search_locations:
        found = sorted(Path(location).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if found:
            return found[-1]
    raise BuildError("blender_ext.py not found inside the bpy module")


def blender_ext(*args: str) -> None:
    cmd = [sys.executable, str(blender_ext_script()), *args]
    if subprocess.run(cmd).returncode != 0:
        raise BuildError("failed: blender_ext.py " + " ".join(args))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-split", action="store_true", help="one zip for all platforms")
    parser.add_argument("--offline", action="store_true", help="use cached wheels only")
    parser.add_argument("--download-only", action="store_true", help="fetch and check the wheels, build nothing")
    parser.add_argument("--output-dir", type=Path, default=REPO / "dist", help="where the zips go (default dist/)")
    args = parser.parse_args(argv)
    try:
        with open(REPO / "blender_manifest.toml", "rb") as fh:
            manifest = tomllib.load(fh)
        download_wheels(args.offline)
        check_manifest_wheels(manifest)
        if args.download_only:
            return 0
        blender_ext("validate", str(REPO))
        out = args.output_dir.resolve()
        out.mkdir(parents=True, exist_ok=True)
        stem = f"{manifest['id']}-{manifest['version']}"
        if args.no_split:
            zips = [out / f"{stem}.zip"]
            blender_ext("build", "--source-dir", str(REPO), "--output-dir", str(out))
        else:
            zips = [out / f"{stem}-{p.replace('-', '_')}.zip" for p in manifest["platforms"]]
            blender_ext("build", "--source-dir", str(REPO), "--output-dir", str(out), "--split-platforms")
        for z in zips:
            if not z.is_file():
                raise BuildError(f"the builder did not produce {z}")
            blender_ext("validate", str(z))
        print("built:")
        for z in zips:
            print(f"  {z}  {z.stat().st_size / 1e6:.1f} MB")
    except BuildError as ex:
        print(f"build_extension: error: {ex}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
