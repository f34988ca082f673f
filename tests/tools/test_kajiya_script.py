"""The ./kajiya entry point picks a Blender line from locks/ and fails with one clear line when it cannot."""
import os
import pathlib
import shutil
import subprocess

REPO = pathlib.Path(__file__).resolve().parents[2]


def _run(tmp_path, *args):
    env = dict(os.environ, PYENV_ROOT=str(tmp_path / "no-pyenv"))
    env.pop("KAJIYA_BLENDER", None)
    env.pop("KAJIYA_TEST_BACKENDS", None)          # set by --blender all itself on some lines
    return subprocess.run(["bash", str(tmp_path / "kajiya"), *args], capture_output=True, text=True, env=env,
                          timeout=60)


def _fake_checkout(tmp_path, locks):
    shutil.copy(REPO / "kajiya", tmp_path / "kajiya")
    (tmp_path / "locks").mkdir()
    for version, python in locks.items():
        (tmp_path / "locks" / f"blender-{version}.lock").write_text(f"# python {python}\nbpy=={version}\n")


def test_every_lock_names_its_python_and_bpy():
    locks = sorted((REPO / "locks").glob("blender-*.lock"))
    assert [p.stem for p in locks] == ["blender-4.2", "blender-4.5", "blender-5.0", "blender-5.2", "blender-5.3"]
    for lock in locks:
        version = lock.stem.split("-")[1]
        lines = lock.read_text().splitlines()
        python = "3.11" if version < "5.1" else "3.13"     # what each Blender line embeds
        assert lines[0] == f"# python {python}", lock.name
        assert any(line.startswith(f"bpy=={version}.") for line in lines), lock.name
        assert all("==" in line for line in lines if line and not line.startswith("#")), lock.name


def test_versions_lists_the_locks(tmp_path):
    _fake_checkout(tmp_path, {"4.2": "3.11", "5.3": "3.13", "4.5": "3.11"})
    proc = _run(tmp_path, "versions")
    assert proc.returncode == 0 and proc.stdout.split() == ["4.2", "4.5", "5.3"]


def test_unknown_blender_is_one_line_and_exit_2(tmp_path):
    _fake_checkout(tmp_path, {"5.3": "3.13"})
    proc = _run(tmp_path, "test", "--blender", "6.0")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "kajiya: unknown Blender '6.0': choose one of 5.3 (locks/blender-<V>.lock)"


def test_missing_python_is_named(tmp_path):
    _fake_checkout(tmp_path, {"9.9": "3.99"})
    proc = _run(tmp_path, "test", "--blender", "9.9")
    assert proc.returncode == 2
    assert "Blender 9.9 needs Python 3.99" in proc.stderr and "KAJIYA_PYTHON_3_99" in proc.stderr
    assert not (tmp_path / ".venv").exists()


def test_all_is_for_tests_only(tmp_path):
    _fake_checkout(tmp_path, {"5.3": "3.13"})
    proc = _run(tmp_path, "render", "--blender", "all", "a.blend", "out")
    assert proc.returncode == 2 and "--blender all is for 'test' only" in proc.stderr


def test_all_runs_the_core_once_per_core_environment(tmp_path):
    """--blender all: the first line of each set of locks that pin the same Python and packages but bpy runs the
    whole suite on both backends; the others run the bpy tests on COMPILED, with the caller's pytest arguments."""
    pins = {"4.2": ("3.11", "numpy==1.26.4"), "4.5": ("3.11", "numpy==1.26.4  # a comment is not a pin"),
            "5.0": ("3.11", "numpy==2.0.0"), "5.3": ("3.13", "numpy==2.0.0")}
    _fake_checkout(tmp_path, {})
    log = tmp_path / "log"
    for version, (python, numpy) in pins.items():
        lock = tmp_path / "locks" / f"blender-{version}.lock"
        lock.write_text(f"# python {python}\n# Blender {version}\nbpy=={version}.1\n{numpy}\n")
        venv = tmp_path / ".venv" / f"blender-{version}"
        (venv / "bin").mkdir(parents=True)
        fake = venv / "bin" / "python"
        fake.write_text(f'#!/bin/sh\necho "{version} ${{KAJIYA_TEST_BACKENDS:-both}} $*" >> {log}\n')
        fake.chmod(0o755)
        digest = subprocess.run(["sha256sum", str(lock)], capture_output=True, text=True).stdout.split()[0]
        (venv / ".lock.sha256").write_text(digest + "\n")
    proc = _run(tmp_path, "test", "--blender", "all", "-k", "x")
    assert proc.returncode == 0, proc.stderr
    assert log.read_text().splitlines() == [
        "4.2 both -m pytest -k x",
        "4.5 COMPILED -m pytest --ignore=tests/core -k x",
        "5.0 both -m pytest -k x",                        # another numpy
        "5.3 both -m pytest -k x"]                        # another Python
    assert "Blender 4.5   passed" in proc.stderr and "the core as on an earlier line" in proc.stderr
