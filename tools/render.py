"""Render a .blend with Kajiya to OUT_STEM.exr (linear, float) and OUT_STEM.png (the scene's view transform).

    ./kajiya render blend_scenes/cornell_box.blend out/cornell_box [--samples N] [--seed S] [--engine CYCLES]

Exit status: 0 when both files were written; 2 when the scene cannot be opened or the outputs cannot be written
(checked before rendering); 1 when the render failed or an output had to be saved to the temp folder instead; 130
when cancelled with Ctrl-C (the image so far is kept as OUT_STEM.partial.exr; a second Ctrl-C quits at once).
Outputs are written under a temporary name and renamed when complete: OUT_STEM.exr is never half an image.
"""
import argparse
import importlib
import os
import pathlib
import signal
import sys
import time
import traceback

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import addon_loader  # noqa: E402
import render_files  # noqa: E402

PROG = "kajiya render"
BAD_INPUT, FAILED, CANCELLED = 2, 1, 130


def say(message):
    """One line on stderr, prefixed like every message of this command."""
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("blend")
    ap.add_argument("out_stem", help="output path without extension; .exr and .png are written")
    ap.add_argument("--samples", type=int)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--engine", default="KAJIYA", help="KAJIYA (default) or CYCLES, for comparison")
    args = ap.parse_args(argv)

    # everything that can be checked without Blender is, before bpy starts
    stem = pathlib.Path(args.out_stem).resolve()
    exr, png = pathlib.Path(f"{stem}.exr"), pathlib.Path(f"{stem}.png")
    info, problem = render_files.preflight(args.blend, [exr, png], f"{args.out_stem}.exr")
    if problem:
        say(problem)
        return BAD_INPUT

    import bpy
    problem = render_files.unreadable_version(info, bpy.app.version)
    if problem:
        say(f"cannot open {args.blend}: {problem}")
        return BAD_INPUT
    module = addon_loader.register()
    engine = importlib.import_module(f"{module.__name__}.addon.engine")
    install_cancel_handler(engine, args.engine)
    try:
        bpy.ops.wm.open_mainfile(filepath=str(pathlib.Path(args.blend).resolve()))
    except RuntimeError as exc:
        say(f"cannot open {args.blend}: {render_files.open_failure(info, bpy.app.version, exc)}")
        return BAD_INPUT
    scene = bpy.context.scene
    try:
        scene.render.engine = args.engine
    except TypeError:
        say(f"unknown engine {args.engine!r}: KAJIYA (default) or CYCLES")
        return BAD_INPUT
    if args.samples is not None:
        scene.kajiya.samples = args.samples
        scene.cycles.samples = args.samples
    if args.seed is not None:
        scene.kajiya.seed = args.seed
        scene.cycles.seed = args.seed
    if engine.cancel_requested():
        say("cancelled before the render started; nothing written")
        return CANCELLED
    return render_and_save(bpy, scene, engine, exr, png)


def render_and_save(bpy, scene, engine, exr, png):
    """Render to a temporary EXR beside ``exr``, then rename it and the PNG made from it into place (or keep a
    cancelled render's image as .partial.exr). Returns the exit status."""
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    tmp_exr = render_files.temp_name(exr)
    scene.render.filepath = str(tmp_exr)
    scene.render.use_file_extension = False
    start = time.perf_counter()
    blender_error = None
    try:
        bpy.ops.render.render(write_still=True)
    except RuntimeError as exc:          # e.g. Blender could not save the image; it said so on the console
        blender_error = render_files.blender_words(exc)
    seconds = time.perf_counter() - start
    if engine.cancel_requested():
        return keep_partial(tmp_exr, exr, png, seconds)

    def rescue_exr(path):                # the render is still in memory: save it from the Render Result
        bpy.data.images["Render Result"].save_render(str(path), scene=scene)
    written, problem = render_files.place(tmp_exr, exr, rescue=rescue_exr,
                                          missing=blender_error or "Blender did not write it")
    if written is None:
        say(f"render failed: {exr} was not written: {problem} (see the errors above)")
        return FAILED
    image = bpy.data.images.load(str(written))
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    tmp_png = render_files.temp_name(png)

    def save_png(path):
        image.save_render(str(path), scene=scene)
    png_error = None
    try:
        save_png(tmp_png)
    except RuntimeError as exc:          # place() finds no file and saves it to the temp folder instead
        png_error = render_files.blender_words(exc)
    written_png, problem_png = render_files.place(tmp_png, png, rescue=save_png,
                                                  missing=png_error or "Blender did not write it")
    status = 0
    for final, got, why in ((exr, written, problem), (png, written_png, problem_png)):
        if why is not None:
            status = FAILED
            where = f"saved it as {got} instead" if got is not None else "it is lost"
            say(f"cannot write {final}: {why}; {where}")
    if status == 0:
        print(f"wrote {exr} and {png} in {seconds:.2f} s", flush=True)
    return status


def keep_partial(tmp_exr, exr, png, seconds):
    """A cancelled render: nothing under the final names; the image so far goes to <stem>.partial.exr."""
    partial = render_files.partial_name(exr)
    try:
        os.replace(tmp_exr, partial)
        kept = f"the image so far is in {partial}"
    except OSError:                      # not written (cancelled before the first wave) or not movable
        try:
            os.unlink(tmp_exr)
        except OSError:
            pass
        kept = "no partial image was saved"
    say(f"cancelled after {seconds:.1f} s; {kept}; {exr.name} and {png.name} not written")
    return CANCELLED


def install_cancel_handler(engine, engine_name):
    """Ctrl-C asks the Kajiya engine to stop within one wave (engine.request_cancel); a second Ctrl-C quits at once.

    Other engines (Cycles) run in C++ and never give the Python handler a chance to run, so Ctrl-C keeps its
    default there: the process ends at once, before any output is renamed into place. Forked render workers inherit
    this handler: they go on with their wave (the parent stops them), and quit at once on a second Ctrl-C."""
    if engine_name != "KAJIYA":
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        return
    owner = os.getpid()

    def on_sigint(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        engine.request_cancel()
        if os.getpid() == owner:     # os.write: print() may be interrupted inside a write to the same stream
            os.write(2, f"\n{PROG}: cancelling the render (Ctrl-C again to quit at once)\n".encode())
    signal.signal(signal.SIGINT, on_sigint)


def run(argv=None):
    """main() ended through addon_loader.exit_process on every path: bpy 4.2 segfaults at interpreter exit once a
    class is registered, which would turn any exit status into 139."""
    try:
        code = main(argv)
    except SystemExit as exc:            # argparse: --help, usage errors (it printed the message)
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else BAD_INPUT)
    except KeyboardInterrupt:            # Ctrl-C before the cancel handler was installed (importing bpy)
        say("cancelled; nothing written")
        code = CANCELLED
    except Exception:                    # a bug: show it, and still exit through exit_process
        traceback.print_exc()
        code = FAILED
    addon_loader.exit_process(code)


if __name__ == "__main__":
    run()
