"""The backend setting (scene.kajiya.backend), the kernel cache folder, compiling ahead at registration, and the NumPy
fallback said once (issue 14).

The fallback runs in fresh interpreters (one bpy per process) with numba made unimportable before anything loads: a
meta-path finder refuses numba and llvmlite, so the add-on meets the ModuleNotFoundError a Blender without a numba
wheel would. KAJIYA_DISABLE_NUMBA=1 (the core's own switch) is checked the same way.
"""
import json
import os
import subprocess
import sys
import threading
import time

import bpy
import numpy as np
import pytest

from kajiya_testing import REPO

FALLBACK_TAIL = "; rendering with the NumPy core"


def test_backend_setting_defaults_to_auto_and_reaches_the_core(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)
    s = bpy.context.scene.kajiya
    assert s.backend == 'AUTO'
    prop = s.bl_rna.properties["backend"]
    assert [item.identifier for item in prop.enum_items] == ['AUTO', 'COMPILED', 'NUMPY']
    assert all(len(item.description) > 30 for item in prop.enum_items)       # tooltips an artist can read
    assert s.to_core(bpy.context.scene).backend == 'AUTO'
    for value in ('COMPILED', 'NUMPY'):
        s.backend = value
        assert s.to_core(bpy.context.scene).backend == value
    s.property_unset("backend")


def test_performance_panel_shows_threads_and_backend(kajiya):
    import types

    from kajiya.addon import ui
    calls = []

    class Layout:
        def prop(self, data, name, **_):
            calls.append(name)

        def __getattr__(self, name):
            return lambda *a, **k: Layout()

    panel = ui.KajiyaButtonsPanel()
    panel.layout = Layout()
    context = types.SimpleNamespace(scene=bpy.context.scene, engine="KAJIYA")
    ui.KAJIYA_RENDER_PT_performance.draw(panel, context)
    assert calls == ["threads_mode", "threads", "backend"]
    assert ui.KAJIYA_RENDER_PT_performance.is_registered


def test_fallback_message_once_per_session_and_never_when_chosen(kajiya, monkeypatch):
    from kajiya.addon import backend
    monkeypatch.setattr(backend, "_said", set())
    note = "compiled kernels unavailable: ModuleNotFoundError: No module named 'numba'"
    assert backend.fallback_message('NUMPY', 'NUMPY', "the NumPy backend was chosen") is None
    assert backend.fallback_message('AUTO', 'COMPILED', "") is None
    assert backend.fallback_message('AUTO', 'NUMPY', "") is None
    assert backend.fallback_message('AUTO', 'NUMPY', note) == note + FALLBACK_TAIL
    assert backend.fallback_message('AUTO', 'NUMPY', note) is None                 # said once
    assert backend.fallback_message('AUTO', 'NUMPY', note + FALLBACK_TAIL) is None  # the core's spelling too
    other = "compiled kernels do not cover the Whitted estimator"
    assert backend.fallback_message('AUTO', 'NUMPY', other) == other + FALLBACK_TAIL
    assert backend.stats_text('COMPILED') == "compiled" and backend.stats_text('NUMPY') == "NumPy core"
    assert backend.stats_text("") == ""


def test_registration_started_a_daemon_compile(kajiya):
    from kajiya.addon import backend
    thread = backend._WARM["thread"]
    assert thread is not None and thread.daemon and thread.name == "kajiya-warm-kernels"
    kajiya.unregister()
    kajiya.register()
    assert backend._WARM["thread"] is thread             # once per process, whatever registers again


def test_a_render_waits_for_the_compile_and_says_so(kajiya, monkeypatch, tmp_path, capfd):
    """While the registration's compile runs, a render that will use the kernels waits for it with the status
    "Compiling kernels (first render only)…" (printed in batch), and Esc stops the wait."""
    import kajiya.engine_core as core
    from kajiya.addon import backend
    from kajiya_testing import open_with_kajiya, render_to_exr
    release = threading.Event()
    slow = threading.Thread(target=release.wait, args=(60,), daemon=True)      # the fake compile: released below
    slow.start()
    monkeypatch.setitem(backend._WARM, "thread", slow)
    said = []
    stop = [False]
    waiter = threading.Thread(target=lambda: said.append(backend.wait_warm(said.append, lambda: stop[0], 0.02)))
    waiter.start()
    time.sleep(0.2)
    assert waiter.is_alive() and said == [backend.COMPILING]
    stop[0] = True                                        # Esc while waiting
    waiter.join(2)
    assert said == [backend.COMPILING, False]

    # through a render: the engine waits when its backend resolves to COMPILED (faked here: the core decides
    # again itself and renders with what it can load)
    monkeypatch.setattr(core, "resolve_backend", lambda chosen: ("COMPILED", None))
    real_wait = backend.wait_warm

    def wait_then_release(*args, **kwargs):       # the compile "ends" 0.5 s into the wait, however slow the export
        threading.Timer(0.5, release.set).start()
        return real_wait(*args, **kwargs)
    monkeypatch.setattr(backend, "wait_warm", wait_then_release)
    scene = open_with_kajiya("furnace", samples=1)
    capfd.readouterr()
    t0 = time.perf_counter()
    img = render_to_exr(scene, tmp_path / "waited.exr")
    out = capfd.readouterr().out
    assert time.perf_counter() - t0 >= 0.3
    assert out.count("Kajiya: Compiling kernels (first render only)\u2026") == 1, out
    assert np.all(np.isfinite(img))


def test_compiling_status_is_the_issue_text(kajiya):
    from kajiya.addon import backend
    assert backend.COMPILING == "Compiling kernels (first render only)\u2026"


# ---- fresh interpreters: numba unimportable ------------------------------------------------------------------------

_SCRIPT = r"""
import json, os, sys
blocked = []
if os.environ.get("TEST_BLOCK_NUMBA"):
    class NoNumba:                  # what a Blender without a numba wheel for its Python sees
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("numba", "llvmlite"):
                blocked.append(name)
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None
    sys.meta_path.insert(0, NoNumba())
sys.path[:0] = [os.path.join(os.environ["REPO"], "tools")]
import time
import bpy
import numpy as np
import addon_loader, references
t0 = time.perf_counter()
module = addon_loader.register()
out = {"register_seconds": time.perf_counter() - t0}
backend = sys.modules[module.__name__ + ".addon.backend"]
backend._WARM["thread"].join(60)
out["warm_reason"], out["warm_error"] = backend._WARM["reason"], backend._WARM["error"]
out["legacy_cache"] = backend.cache_dir(module.__name__)
out["extension_cache"] = backend.cache_dir("bl_ext.user_default.kajiya")
scene, _ = addon_loader.open_scene("furnace", engine="KAJIYA")
scene.kajiya.samples = 2
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.use_file_extension = False
renders = []
for i, choice in enumerate(("AUTO", "AUTO", "COMPILED")):
    scene.kajiya.backend = choice
    scene.render.filepath = os.path.join(os.environ["OUT"], f"r{i}.exr")
    print(f"=== render {i} {choice}", flush=True)
    try:
        bpy.ops.render.render(write_still=True)
        error = None
    except RuntimeError as exc:
        error = str(exc)
    img = references.read_exr(scene.render.filepath)[0] if os.path.exists(scene.render.filepath) else None
    renders.append({"choice": choice, "error": error, "wrote": img is not None,
                    "finite": bool(img is not None and np.isfinite(img).all()),
                    "min": float(img[..., 0].min()) if img is not None else None,
                    "max": float(img[..., 0].max()) if img is not None else None})
out["renders"] = renders
out["numba_imported"] = "numba" in sys.modules and sys.modules["numba"] is not None
out["blocked"] = sorted(set(blocked))
print("RESULT:" + json.dumps(out), flush=True)
addon_loader.exit_process(0)
"""


def _run_without_numba(tmp_path, **env):
    out = tmp_path / "out"
    out.mkdir()
    user = tmp_path / "blender_user"
    user.mkdir()
    full_env = dict(os.environ, REPO=str(REPO), OUT=str(out), BLENDER_USER_RESOURCES=str(user),
                    PYTHONPATH=str(REPO / "tools"), **env)
    proc = subprocess.run([sys.executable, "-c", _SCRIPT], cwd=REPO, env=full_env, capture_output=True, text=True,
                          timeout=300)
    log = f"--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert proc.returncode == 0, log
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT:")]
    assert lines, log
    return json.loads(lines[-1][len("RESULT:"):]), proc.stdout + proc.stderr, user, log


@pytest.mark.parametrize("how", ["blocked", "disabled"])
def test_numba_unimportable_renders_with_numpy_said_once(tmp_path, how):
    env = {"TEST_BLOCK_NUMBA": "1"} if how == "blocked" else {"KAJIYA_DISABLE_NUMBA": "1"}
    env.setdefault("KAJIYA_DISABLE_NUMBA", "")
    result, text, user, log = _run_without_numba(tmp_path, **env)
    assert result["register_seconds"] < 5, log         # the compile ahead never blocks the registration
    reason = result["warm_reason"]
    assert reason and result["warm_error"] is None, log
    if how == "blocked":
        assert result["blocked"] and not result["numba_imported"], log        # the blocker was hit, numba absent
        if (REPO / "engine_core" / "kernels" / "path.py").exists():
            assert "numba" in reason, reason
    else:
        assert reason == "KAJIYA_DISABLE_NUMBA is set", reason

    auto1, auto2, compiled = result["renders"]
    for r in (auto1, auto2):               # rendered: the furnace's exact values, with the NumPy core
        assert r["error"] is None and r["wrote"] and r["finite"], (r, log)
        assert abs(r["min"] - 0.8) < 1e-4 and r["max"] == 1.0, (r, log)
    message = f"compiled kernels unavailable: {reason}{FALLBACK_TAIL}"
    warnings = [ln for ln in text.splitlines() if "rendering with the NumPy core" in ln]
    assert text.count("Warning: " + message) == 1, (message, warnings, log)     # said once in two renders
    summaries = [ln for ln in text.splitlines() if ln.startswith("Kajiya: Sample 2/2")]
    assert len(summaries) == 2 and all(ln.endswith(", NumPy core") for ln in summaries), summaries

    # Compiled asked for: a clear error, nothing rendered, and it names the reason and the way out
    assert compiled["error"] and not compiled["wrote"], (compiled, log)
    assert f"compiled kernels unavailable: {reason}" in compiled["error"], compiled["error"]
    assert "Automatic" in compiled["error"], compiled["error"]
    assert "Traceback" not in text, log

    # the kernel cache: the legacy add-on (this repository) keeps NUMBA_CACHE_DIR (tests/conftest.py sets it);
    # an extension gets its user folder
    assert result["legacy_cache"] == os.environ.get("NUMBA_CACHE_DIR"), log
    expected = user / "extensions" / ".user" / "user_default" / "kajiya" / "kernels"
    assert result["extension_cache"] == str(expected) and expected.is_dir(), (result["extension_cache"], log)


# ---- what the cache saves (needs the compiled kernels) ------------------------------------------------------------

_WARM_SCRIPT = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import engine_core
t0 = time.perf_counter()
reason = engine_core.warm_kernels()
print("RESULT:" + json.dumps({"seconds": time.perf_counter() - t0, "reason": reason}), flush=True)
"""


@pytest.mark.slow
def test_warm_cache_adds_at_most_1_5_s(tmp_path):
    """warm() in a fresh process with an empty cache (the first render on a computer), then again with it full:
    the second is what every later session's first render pays (issue 14: <= 1.5 s)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), KAJIYA_DISABLE_NUMBA="")
    times = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", _WARM_SCRIPT, str(REPO)], env=env, capture_output=True,
                              text=True, timeout=900)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        result = json.loads(proc.stdout.splitlines()[-1][len("RESULT:"):])
        if result["reason"]:
            pytest.skip(f"compiled kernels unavailable: {result['reason']}")
        times.append(result["seconds"])
    print(f"warm(): cold cache {times[0]:.2f} s, warm cache {times[1]:.2f} s")
    assert times[1] <= 1.5, times
