"""./kajiya render (tools/render.py) fails well: bad scenes and unwritable outputs give one clear line and exit 2
before anything renders; a failed final write lands in the temp folder; Ctrl-C exits 130 leaving nothing under the
final names; batch renders print a progress line about once a second.

Every render runs as a subprocess with this interpreter (one bpy per process; this process never imports bpy), with
TMPDIR in the test's folder. tools/render_files.py (no bpy) is tested directly.
"""
import gzip
import importlib.metadata
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest

import render_files
from kajiya_testing import REPO

pytestmark = pytest.mark.usefixtures("warm_kernels")   # subprocesses share this process's kernel cache

RENDER = REPO / "tools" / "render.py"
SCENES = REPO / "blend_scenes"
FURNACE = SCENES / "furnace.blend"
CORNELL = SCENES / "cornell_box.blend"
EXR_MAGIC, PNG_MAGIC = b"\x76\x2f\x31\x01", b"\x89PNG"
BPY_VERSION = importlib.metadata.version("bpy")            # "5.3.1", as bpy.app.version prints it


def _env(tmp_path):
    """This environment with TMPDIR in the test's folder: the fallback outputs (and Blender's own temp folders,
    which a process ended by os._exit leaves behind) stay out of /tmp."""
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(tmp)}


def kajiya_render(tmp_path, *args, timeout=120):
    """Run ``tools/render.py ARGS`` to completion; the CompletedProcess (text)."""
    return subprocess.run([sys.executable, str(RENDER), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=_env(tmp_path))


def our_line(proc, *words):
    """The one line render.py said on stderr (checked: exactly one, no traceback, holding ``words``)."""
    assert "Traceback" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    ours = [line for line in proc.stderr.splitlines() if line.startswith("kajiya render: ")]
    assert len(ours) == 1, proc.stderr
    for word in words:
        assert word in ours[0], ours[0]
    return ours[0]


def assert_fails_before_blender(proc, *words):
    """Exit 2 with only our line: nothing else printed, so Blender never started (and it took no time)."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    line = our_line(proc, *words)
    assert proc.stderr == line + "\n" and proc.stdout == "", (proc.stdout, proc.stderr)


def _magic(path, magic):
    with open(path, "rb") as fh:
        return fh.read(len(magic)) == magic


# ---- the scene -------------------------------------------------------------------------------------------------

def _zstd_cut(path):
    zstandard = pytest.importorskip("zstandard")          # a dependency of the bpy wheel
    path.write_bytes(zstandard.ZstdCompressor().compress(b"BLENDER-v402REND" + bytes(4096))[:9])


SCENE_CASES = {
    "missing": (lambda p: None, "no such file"),
    "directory": (lambda p: p.mkdir(), "is a directory"),
    "empty": (lambda p: p.write_bytes(b""), "not a Blender file"),
    "text": (lambda p: p.write_text("this is not a scene\n"), "not a Blender file"),
    "cut_compressed": (_zstd_cut, "damaged or truncated compressed file"),
}


@pytest.mark.parametrize("case", SCENE_CASES)
def test_unopenable_scene_is_one_line_before_blender_starts(tmp_path, case):
    make, reason = SCENE_CASES[case]
    scene = tmp_path / "scene.blend"
    make(scene)
    proc = kajiya_render(tmp_path, scene, tmp_path / "out" / "x")
    assert_fails_before_blender(proc, f"kajiya render: cannot open {scene}: {reason}")
    assert not (tmp_path / "out").exists()


def test_truncated_blend_with_a_valid_header_is_one_line(tmp_path):
    """The header passes the check; Blender's open_mainfile raises RuntimeError, reported in one line."""
    scene = tmp_path / "cut.blend"
    scene.write_bytes(b"BLENDER-v402REND" + bytes(512))
    proc = kajiya_render(tmp_path, scene, tmp_path / "x")
    assert proc.returncode == 2
    our_line(proc, f"cannot open {scene}: damaged or truncated Blender file")
    assert "wrote" not in proc.stdout


def test_half_copied_scene_is_one_line(tmp_path):
    """A real scene cut in half (an interrupted copy)."""
    scene = tmp_path / "half.blend"
    data = FURNACE.read_bytes()
    scene.write_bytes(data[:len(data) // 2])
    written_by = render_files.inspect_blend(scene).version
    running = tuple(int(v) for v in BPY_VERSION.split(".")[:2])
    proc = kajiya_render(tmp_path, scene, tmp_path / "x")
    assert proc.returncode == 2
    our_line(proc, f"cannot open {scene}: ",
             "cannot read" if written_by and written_by > running else "damaged or truncated Blender file")


def test_blend_from_a_newer_blender_says_so(tmp_path):
    """Version 9.9 in the 5.0 header format: 4.2 refuses it before opening (it would say "not a blend file"), 5.x
    after Blender's open fails."""
    scene = tmp_path / "future.blend"
    scene.write_bytes(b"BLENDER17-01v0909" + bytes(512))
    proc = kajiya_render(tmp_path, scene, tmp_path / "x")
    assert proc.returncode == 2
    our_line(proc, f"cannot open {scene}: written by Blender 9.9, which this Blender {BPY_VERSION} cannot read")


def test_inspect_blend_reads_every_header_kind(tmp_path):
    zstandard = pytest.importorskip("zstandard")
    old, new = b"BLENDER-v402REND" + bytes(64), b"BLENDER17-01v0503REND" + bytes(64)
    cases = {"old.blend": (old, (4, 2), False), "new.blend": (new, (5, 3), True),
             "gzip.blend": (gzip.compress(b"BLENDER_V279REND" + bytes(64)), (2, 79), False),
             "zstd.blend": (zstandard.ZstdCompressor().compress(new), (5, 3), True)}
    for name, (data, version, new_format) in cases.items():
        (tmp_path / name).write_bytes(data)
        info = render_files.inspect_blend(tmp_path / name)
        assert (info.problem, info.version, info.new_format) == (None, version, new_format), name
    for scene in SCENES.glob("*.blend"):
        assert render_files.inspect_blend(scene).problem is None, scene
    future = render_files.inspect_blend(tmp_path / "new.blend")
    assert render_files.unreadable_version(future, (4, 2, 23)) == \
        "written by Blender 5.3, which this Blender 4.2.23 cannot read"
    assert render_files.unreadable_version(future, (5, 3, 1)) is None


# ---- the outputs -----------------------------------------------------------------------------------------------

def test_output_under_a_regular_file_is_refused_before_rendering(tmp_path):
    """A parent (or grandparent) that is a file: root cannot write there either."""
    (tmp_path / "afile").write_text("in the way")
    for stem in (tmp_path / "afile" / "x", tmp_path / "afile" / "sub" / "x"):
        proc = kajiya_render(tmp_path, FURNACE, stem)
        assert_fails_before_blender(proc, f"cannot write {stem}.exr: {tmp_path / 'afile'} is a file, not a folder")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_output_under_proc_is_refused_before_rendering(tmp_path):
    proc = kajiya_render(tmp_path, FURNACE, "/proc/kajiya-test/x")
    assert_fails_before_blender(proc, "cannot write /proc/kajiya-test/x.exr: "
                                      "cannot create the folder /proc/kajiya-test")


def test_output_name_taken_by_a_directory_is_refused_before_rendering(tmp_path):
    (tmp_path / "x.exr").mkdir()
    proc = kajiya_render(tmp_path, FURNACE, tmp_path / "x")
    assert_fails_before_blender(proc, f"{tmp_path / 'x.exr'} is a directory")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write a read-only folder")
def test_read_only_output_folder_is_refused_before_rendering(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        proc = kajiya_render(tmp_path, FURNACE, folder / "x")
    finally:
        folder.chmod(0o755)
    assert_fails_before_blender(proc, f"the folder {folder} is not writable (permission denied)")
    assert list(folder.iterdir()) == []


def test_render_writes_exr_and_png_under_their_final_names(tmp_path):
    """The folder is created; only the two outputs are left in it (no temporary or probe file)."""
    stem = tmp_path / "new" / "folder" / "furnace"
    proc = kajiya_render(tmp_path, FURNACE, stem, "--samples", "2")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr and "kajiya render:" not in proc.stderr
    assert sorted(p.name for p in stem.parent.iterdir()) == ["furnace.exr", "furnace.png"]
    assert _magic(f"{stem}.exr", EXR_MAGIC) and _magic(f"{stem}.png", PNG_MAGIC)
    assert f"wrote {stem}.exr and {stem}.png" in proc.stdout


def test_unknown_engine_is_one_line(tmp_path):
    proc = kajiya_render(tmp_path, FURNACE, tmp_path / "x", "--engine", "NOPE")
    assert proc.returncode == 2
    our_line(proc, "unknown engine 'NOPE'")


def test_usage_error_exits_2(tmp_path):
    proc = kajiya_render(tmp_path)
    assert proc.returncode == 2 and "usage: kajiya render" in proc.stderr and "Traceback" not in proc.stderr


def test_output_folder_gone_at_the_end_is_saved_to_the_temp_folder(tmp_path):
    """The output folder becomes a file once the scene is open (after the checks): Blender cannot save, so both
    images go to the temp folder from the Render Result, each said in one line, exit 1."""
    folder, stem = tmp_path / "out", tmp_path / "out" / "cornell"
    proc = subprocess.Popen([sys.executable, str(RENDER), str(CORNELL), str(stem), "--samples", "8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    try:
        for line in proc.stdout:
            if "Read blend:" in line or line.startswith("Kajiya |"):
                shutil.rmtree(folder)
                folder.write_text("in the way")
                break
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, (stdout, stderr)
    assert "Traceback" not in stdout + stderr and "wrote" not in stdout
    ours = [line for line in stderr.splitlines() if line.startswith("kajiya render: ")]
    assert len(ours) == 2, stderr
    for line, final, magic in zip(ours, (f"{stem}.exr", f"{stem}.png"), (EXR_MAGIC, PNG_MAGIC)):
        m = re.fullmatch(rf"kajiya render: cannot write {re.escape(final)}: .+; saved it as (.+) instead", line)
        assert m, line
        saved = m.group(1)
        assert os.path.dirname(saved) == str(tmp_path / "tmp") and _magic(saved, magic), line


def test_place_renames_a_finished_output_into_place(tmp_path):
    tmp, final = tmp_path / "x.tmp-1.exr", tmp_path / "x.exr"
    tmp.write_bytes(b"image")
    assert render_files.place(tmp, final) == (final, None)
    assert final.read_bytes() == b"image" and not tmp.exists()


@pytest.fixture
def temp_folder(tmp_path, monkeypatch):
    folder = tmp_path / "tmpdir"
    folder.mkdir()
    monkeypatch.setattr(render_files.tempfile, "tempdir", str(folder))
    return folder


def test_place_moves_the_output_to_the_temp_folder_when_the_rename_fails(tmp_path, temp_folder, monkeypatch):
    tmp, final = tmp_path / "x.tmp-1.exr", tmp_path / "x.exr"
    tmp.write_bytes(b"image")

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(dst))
    monkeypatch.setattr(render_files.os, "replace", refuse)
    path, problem = render_files.place(tmp, final)
    assert problem == "permission denied"
    assert path.parent == temp_folder and path.suffix == ".exr" and path.read_bytes() == b"image"
    assert not tmp.exists() and not final.exists()


def test_place_rescues_an_output_that_was_not_written(tmp_path, temp_folder):
    calls = []

    def rescue(path):
        calls.append(path)
        path.write_bytes(b"from memory")
    path, problem = render_files.place(tmp_path / "x.tmp-1.png", tmp_path / "x.png", rescue=rescue,
                                       missing="Blender could not save it")
    assert problem == "Blender could not save it" and calls == [path]
    assert path.parent == temp_folder and path.read_bytes() == b"from memory"


def test_place_says_when_nothing_could_be_saved(tmp_path, temp_folder):
    def rescue(path):
        raise RuntimeError("Error: Image 'Render Result' could not be saved")
    path, problem = render_files.place(tmp_path / "x.tmp-1.exr", tmp_path / "x.exr", rescue=rescue)
    assert path is None
    assert problem == ("it was not written; saving it to the temp folder failed too "
                       "(Image 'Render Result' could not be saved)")
    assert list(temp_folder.iterdir()) == [] and list(tmp_path.glob("x*")) == []


# ---- Ctrl-C and the progress line ------------------------------------------------------------------------------

PROGRESS = re.compile(r"Kajiya \| Sample (\d+)/4096 \| (\d+\.\d) % \| elapsed (\d+):(\d\d) \| "
                      r"ETA (?:(?:\d+:)?\d+:\d\d|--:--)")       # --:-- until a sample has finished (a loaded machine)
LINES_BEFORE_CTRL_C = 3


def _progress_has_advanced(stdout):
    """Three progress lines or more, and a later one counts more samples than the first: on a loaded machine the
    first samples can take longer than three lines (CI saw 'Sample 0/4096' three times on Blender 5.0's line)."""
    samples = [int(m.group(1)) for m in map(PROGRESS.fullmatch, stdout) if m]
    return len(samples) >= LINES_BEFORE_CTRL_C and max(samples) > samples[0]


@pytest.fixture(scope="module")
def cancelled_render(tmp_path_factory):
    """The Cornell box at 4096 spp (minutes), sent Ctrl-C once it has printed three progress lines and its sample
    count has moved (within two minutes). SIGINT goes to its whole process group, as a terminal sends it (forked
    render workers get it too)."""
    tmp_path = tmp_path_factory.mktemp("cancel")
    stem = tmp_path / "cornell"
    proc = subprocess.Popen([sys.executable, str(RENDER), str(CORNELL), str(stem), "--samples", "4096"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp_path),
                            start_new_session=True)
    stdout, stderr, enough = [], [], threading.Event()

    def read(pipe, lines):
        for line in pipe:
            lines.append((time.monotonic(), line.rstrip("\n")))
            if _progress_has_advanced([text for _, text in stdout]):
                enough.set()
    readers = [threading.Thread(target=read, args=(proc.stdout, stdout), daemon=True),
               threading.Thread(target=read, args=(proc.stderr, stderr), daemon=True)]
    for r in readers:
        r.start()
    try:
        deadline = time.monotonic() + 120
        while not enough.wait(timeout=0.2):
            assert proc.poll() is None and time.monotonic() < deadline, (proc.returncode, stdout, stderr)
        sent = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
        ended = time.monotonic()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    for r in readers:
        r.join(timeout=10)
    return SimpleNamespace(returncode=proc.returncode, stdout=stdout, stderr=stderr, stem=stem,
                           seconds_to_stop=ended - sent)


def test_ctrl_c_waits_for_the_sample_count_to_move():
    line = "Kajiya | Sample {}/4096 | 0.0 % | elapsed 00:0{} | ETA --:--"
    assert not _progress_has_advanced([line.format(0, t) for t in (1, 2, 3)])     # CI's loaded 5.0 line
    assert not _progress_has_advanced([line.format(0, 1), line.format(4, 2)])     # two lines are not enough
    assert _progress_has_advanced(["Fra:1 Mem:20M", line.format(0, 1), line.format(0, 2), line.format(4, 3)])


def test_ctrl_c_exits_130_with_nothing_under_the_final_names(cancelled_render):
    r = cancelled_render
    text = "\n".join(line for _, line in r.stdout + r.stderr)
    assert r.returncode == 130, text
    assert r.seconds_to_stop < 30, r.seconds_to_stop                # within a wave, not after 4096 samples
    assert "Traceback" not in text and "wrote" not in text
    folder = r.stem.parent
    assert not (folder / "cornell.exr").exists() and not (folder / "cornell.png").exists()
    assert sorted(p.name for p in folder.glob("cornell*")) == ["cornell.partial.exr"]    # no temporary file left
    assert _magic(folder / "cornell.partial.exr", EXR_MAGIC)
    ours = [line for _, line in r.stderr if line.startswith("kajiya render: ")]
    assert ours[-1].startswith("kajiya render: cancelled after "), ours
    assert f"the image so far is in {folder / 'cornell.partial.exr'}" in ours[-1]
    assert any("(cancelled)" in line for _, line in r.stdout)      # the engine's summary says so too


def test_batch_progress_line_about_once_a_second(cancelled_render):
    lines = [(t, line) for t, line in cancelled_render.stdout if line.startswith("Kajiya |")]
    assert len(lines) >= LINES_BEFORE_CTRL_C
    parsed = [PROGRESS.fullmatch(line) for _, line in lines]
    assert all(parsed), [line for _, line in lines]
    samples = [int(m.group(1)) for m in parsed]
    elapsed = [60 * int(m.group(3)) + int(m.group(4)) for m in parsed]
    assert samples == sorted(samples) and samples[-1] > samples[0], samples
    assert elapsed == sorted(elapsed) and elapsed[-1] > elapsed[0], elapsed
    gaps = [b[0] - a[0] for a, b in zip(lines, lines[1:])]
    # about once a second, not a line per wave (about ten a second): the rate over the whole run, since the reader
    # thread's own arrival times can bunch two lines on a loaded machine
    assert (len(lines) - 1) / (lines[-1][0] - lines[0][0]) < 1 / 0.85, gaps
    assert min(gaps) > 0.3, gaps
    assert max(gaps) < 10, gaps
    # the status line is not printed as well (bpy 4.2 prints every update_stats as a "Fra:" line)
    assert sum(line.startswith("Fra:") for _, line in cancelled_render.stdout) <= 3
