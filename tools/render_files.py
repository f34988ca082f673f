"""The files of ``./kajiya render`` (tools/render.py), without bpy: is the scene a .blend this Blender can open, can
the outputs be written, and putting a finished output in place.

Why here and not in render.py: these checks run before bpy is imported (a mistyped path should fail in a tenth of a
second, not after Blender has started), and the final write's fallback must be testable without rendering.
"""
import errno
import gzip
import os
import pathlib
import re
import shutil
import stat
import tempfile
from dataclasses import dataclass

GZIP_MAGIC = b"\x1f\x8b"                 # compressed .blend before Blender 3.0
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"         # compressed .blend from Blender 3.0 on
# "BLENDER-v402" (pointer size, endianness, 3-digit version: up to 4.x) or "BLENDER17-01v0503" (header size,
# format version, endianness, 4-digit version: 5.0 on). The version is major * 100 + minor either way.
_HEADER = re.compile(rb"BLENDER(?:[_-][vV](?P<old>\d{3})|\d\d-\d\d[vV](?P<new>\d{4}))")
NEW_FORMAT_SINCE = (5, 0)                # Blender before 5.0 cannot read the new header (or what follows it)


@dataclass
class BlendInfo:
    problem: str = None       # why the file cannot be a .blend ("no such file", "not a Blender file"), or None
    version: tuple = None     # (major, minor) of the Blender that wrote it, None when unknown
    new_format: bool = False  # the 5.0 file format (unreadable before 5.0)


def inspect_blend(path):
    """Check ``path`` is a readable .blend by its header alone (no bpy): a BlendInfo whose ``problem`` is a short
    reason for the user, or None. A compressed file whose stream cannot be read here passes with version None:
    Blender has the last word when it opens the file."""
    p = pathlib.Path(path)
    try:
        st = p.stat()
    except (FileNotFoundError, NotADirectoryError):
        return BlendInfo("broken symbolic link" if os.path.islink(p) else "no such file")
    except OSError as exc:                                         # e.g. permission denied on a parent folder
        return BlendInfo(_reason(exc))
    if stat.S_ISDIR(st.st_mode):
        return BlendInfo("is a directory")
    if not stat.S_ISREG(st.st_mode):
        return BlendInfo("not a regular file")
    if st.st_size == 0:
        return BlendInfo("not a Blender file (the file is empty)")
    try:
        head = _uncompressed_head(p)
    except OSError as exc:
        return BlendInfo(_reason(exc))
    if head is None:
        return BlendInfo()
    if not head:                                                 # a compressed stream that breaks at once
        return BlendInfo("damaged or truncated compressed file")
    m = _HEADER.match(head)
    if m is None:
        return BlendInfo("not a Blender file")
    number = int(m.group("old") or m.group("new"))
    return BlendInfo(version=(number // 100, number % 100), new_format=m.group("new") is not None)


def _uncompressed_head(p, size=32):
    """The first ``size`` bytes of the .blend stream (decompressed; fewer, or none, when a compressed stream breaks
    before them), or None when it is zstd and the zstandard module (a dependency of the bpy wheel) is missing."""
    with open(p, "rb") as fh:
        head = fh.read(size)
        if head.startswith(GZIP_MAGIC):
            fh.seek(0)
            try:
                return gzip.GzipFile(fileobj=fh).read(size)
            except (OSError, EOFError):
                return b""
        if head.startswith(ZSTD_MAGIC):
            try:
                import zstandard
            except ImportError:
                return None
            fh.seek(0)
            try:
                return zstandard.ZstdDecompressor().stream_reader(fh).read(size)
            except zstandard.ZstdError:
                return b""
    return head


def unreadable_version(info, running):
    """Why a Blender of version ``running`` (bpy.app.version) cannot read the file before even trying, or None:
    files written by 5.0 or later have a header Blender 4.x reads as "not a blend file"."""
    if info.new_format and tuple(running[:2]) < NEW_FORMAT_SINCE:
        return _newer(info, running)
    return None


def open_failure(info, running, blender_message):
    """The reason to show when Blender refused to open a file whose header looked right: written by a newer
    Blender, or damaged/truncated (with Blender's own words, e.g. "Missing DNA block")."""
    if info.version is not None and info.version > tuple(running[:2]):
        return _newer(info, running)
    text = blender_words(blender_message)
    m = re.search(r"'[^']*'\s*[,:]?\s*(.+)$", text)           # the words after Blender's quoted path
    detail = m.group(1) if m else text
    return f"damaged or truncated Blender file ({detail})" if detail else "damaged or truncated Blender file"


def blender_words(message):
    """A Blender error (a RuntimeError's text) as one line, without "Error: " and "(see console)"."""
    text = " ".join(str(message).split())
    text = re.sub(r"^Error:\s*", "", text)
    return re.sub(r"\s*\(see console\)$", "", text)


def _newer(info, running):
    return (f"written by Blender {info.version[0]}.{info.version[1]}, which this Blender "
            f"{'.'.join(str(v) for v in running)} cannot read")


def output_problem(finals):
    """Check that the output files ``finals`` (paths in one folder) can be written, before rendering: create their
    folder, create and remove a probe file in it. Returns a short reason, or None. Why: a render can take hours and
    Blender finds an unwritable path only when it saves, after the render."""
    folder = pathlib.Path(finals[0]).parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        return f"{_blocking_file(folder)} is a file, not a folder"
    except OSError as exc:
        return f"cannot create the folder {folder}: {_reason(exc)}"
    try:
        for final in finals:
            if os.path.isdir(final):
                return f"{final} is a directory"
        fd, probe = tempfile.mkstemp(prefix=".kajiya-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return f"the folder {folder} is not writable ({_reason(exc)})"
    return None


def preflight(blend, finals, output_label):
    """What can be checked before Blender starts: (BlendInfo of ``blend``, the line saying why the command cannot
    run, or None): ``blend`` cannot be opened (inspect_blend), or the outputs ``finals`` cannot be written
    (output_problem; the line names them as ``output_label``)."""
    info = inspect_blend(blend)
    if info.problem:
        return info, f"cannot open {blend}: {info.problem}"
    problem = output_problem(finals)
    if problem:
        return info, f"cannot write {output_label}: {problem}"
    return info, None


def _blocking_file(folder):
    """The first existing ancestor of ``folder`` (or itself) that is not a directory."""
    for p in (folder, *folder.parents):
        if os.path.lexists(p):
            return p if not os.path.isdir(p) else folder
    return folder


def _reason(exc):
    """An OSError as a few lower-case words: "permission denied", "read-only file system"."""
    return (exc.strerror or str(exc)).lower()


def temp_name(final):
    """Where an output is written before it is complete: beside ``final`` (so os.replace is atomic), with this
    process's id (two renders to one stem never share it) and the real extension (Blender picks formats by it)."""
    final = pathlib.Path(final)
    return final.with_name(f"{final.stem}.tmp-{os.getpid()}{final.suffix}")


def partial_name(final):
    """Where a cancelled render's image is kept: a name that says it is not the finished image."""
    final = pathlib.Path(final)
    return final.with_name(f"{final.stem}.partial{final.suffix}")


def fallback_path(final):
    """A new, unique file in the system's temp folder for an output that could not go to ``final``."""
    final = pathlib.Path(final)
    fd, name = tempfile.mkstemp(prefix=f"{final.stem}-", suffix=final.suffix, dir=tempfile.gettempdir())
    os.close(fd)
    return pathlib.Path(name)


def place(tmp, final, rescue=None, missing="it was not written"):
    """Put a finished output in place: rename ``tmp`` (written beside it) to ``final`` with os.replace, so nobody
    ever sees half a file under the final name. When ``tmp`` is missing (the write failed) or the rename fails,
    save the output in the temp folder instead: move ``tmp`` there, or call ``rescue(path)`` to write it again
    (e.g. from Blender's Render Result), so a long render is not lost. ``missing``: the reason to give when ``tmp``
    does not exist (the writer's own error, when it said one).

    Returns (path, problem): (final, None) on success; (fallback path, reason) when it went to the temp folder;
    (None, reason) when nothing could be saved."""
    tmp, final = pathlib.Path(tmp), pathlib.Path(final)
    problem = missing
    if tmp.is_file():
        try:
            os.replace(tmp, final)
            return final, None
        except OSError as exc:
            problem = _reason(exc)
    fallback = None
    try:
        fallback = fallback_path(final)
        if tmp.is_file():
            shutil.move(str(tmp), str(fallback))
        elif rescue is not None:
            rescue(fallback)
            if fallback.stat().st_size == 0:
                raise OSError(errno.EIO, "nothing was saved")
        else:
            raise OSError(errno.ENOENT, "no copy to save")
        return fallback, problem
    except (OSError, RuntimeError) as exc:
        _remove(fallback)
        detail = _reason(exc) if isinstance(exc, OSError) else blender_words(exc)
        return None, f"{problem}; saving it to the temp folder failed too ({detail})"


def _remove(path):
    """Delete ``path`` if it exists; never raises (clean-up on a failure path)."""
    if path is None:
        return
    try:
        os.unlink(path)
    except OSError:
        pass
