"""Instancing at scale: Kajiya against Cycles on one geometry-nodes scene of N instances of a small mesh.

    python tools/bench_instancing.py [--counts 1000,100000,1000000] [--meshes ico,cube] [--samples 16]
                                     [--size 128] [--max-gb 10] [--out docs/benchmarks/instancing.md]

The scene: one object whose geometry-nodes modifier puts an ico sphere (2 subdivisions: 80 triangles) or a cube
(12 triangles) with a diffuse material on every point of a square grid, 1 m apart; a perspective camera sees the
whole grid from above at an angle, lit by a sun and a grey world. Both engines render it through
bpy.ops.render.render (F12 with write_still: the render depsgraph's evaluation, export or sync, BVH, render, EXR
write) at the same size and samples, 2 threads each.

Every (engine, count) runs in a fresh child process (this script with --child), so that the peak memory of one does
not mix with another's: the peak is the child's ru_maxrss as os.wait4 reports it (bpy itself is ~300 MB of it).
A watchdog kills a child whose resident set passes --max-gb (the machine is shared), and a Kajiya run is skipped
when the previous count's memory per instance, scaled, predicts more than that. Kajiya's export and core times come
from wrapping the engine's export_scene and the core's render() inside the child.

Writes the Markdown table (also printed) with the Kajiya/Cycles ratios of time and peak memory from this one run,
and the largest instance count that fits in 24 GiB, from the memory per instance between the two largest counts.
"""
import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import threading
import time

TOOLS = pathlib.Path(__file__).resolve().parent
REPO = TOOLS.parent
sys.path.insert(0, str(TOOLS))
sys.path.insert(0, str(REPO / "tests"))

MARK = "BENCH_INSTANCING_RESULT "
GIB = 1024 ** 3
MESHES = {"ico": 80, "cube": 12}          # triangles per instance


# ------------------------------------------------------------------------------------------------ in the child
def geometry_nodes_host(tree_name):
    """(host, tree): an object "instancer" with an empty mesh, linked to the scene, whose geometry-nodes modifier
    runs ``tree``, a new node group with one Geometry output (the tests build their instancers on it too)."""
    import bpy
    host = bpy.data.objects.new("instancer", bpy.data.meshes.new("host"))
    bpy.context.scene.collection.objects.link(host)
    tree = bpy.data.node_groups.new(tree_name, 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    host.modifiers.new("instancing", 'NODES').node_group = tree
    return host, tree


def build_scene(count, mesh, size, samples):
    """A fresh file holding the benchmark scene for about ``count`` instances (a near-square grid of rows x
    columns points, so 1000 gives 31 x 32 = 992); returns the number of instances."""
    import bpy
    import addon_loader
    from mathutils import Vector
    compat = addon_loader.compat()
    bpy.ops.wm.read_homefile(use_empty=True)
    columns = max(1, int(round(count ** 0.5)))
    rows = max(1, int(round(count / columns)))
    host, tree = geometry_nodes_host("instancing")
    nodes, links = tree.nodes, tree.links
    grid = nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Vertices X"].default_value, grid.inputs["Vertices Y"].default_value = columns, rows
    grid.inputs["Size X"].default_value, grid.inputs["Size Y"].default_value = columns - 1.0, rows - 1.0
    if mesh == "ico":
        proto = nodes.new("GeometryNodeMeshIcoSphere")
        proto.inputs["Radius"].default_value, proto.inputs["Subdivisions"].default_value = 0.4, 2
    else:
        proto = nodes.new("GeometryNodeMeshCube")
        proto.inputs["Size"].default_value = (0.7, 0.7, 0.7)
    material = bpy.data.materials.new("diffuse")
    shader = compat.ensure_node_tree(material)
    shader.nodes.clear()
    out, bsdf = shader.nodes.new("ShaderNodeOutputMaterial"), shader.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    shader.links.new(bsdf.outputs[0], out.inputs["Surface"])
    set_material = nodes.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = material
    links.new(proto.outputs["Mesh"], set_material.inputs["Geometry"])
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    links.new(grid.outputs["Mesh"], on_points.inputs["Points"])
    links.new(set_material.outputs["Geometry"], on_points.inputs["Instance"])
    links.new(on_points.outputs[0], nodes.new("NodeGroupOutput").inputs[0])

    b_scene = bpy.context.scene
    extent = max(columns, rows)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.location = Vector((0.0, -0.75 * extent, 0.65 * extent))
    cam.rotation_euler = (-cam.location).to_track_quat('-Z', 'Y').to_euler()
    cam.data.clip_start, cam.data.clip_end = 0.1, 10.0 * extent
    b_scene.collection.objects.link(cam)
    b_scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.rotation_euler = 3.0, (0.6, 0.2, 0.3)
    b_scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("grey")
    background = next(n for n in compat.ensure_node_tree(world).nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = (0.05, 0.05, 0.05, 1.0)
    b_scene.world = world
    r = b_scene.render
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    r.threads_mode, r.threads = 'FIXED', 2
    b_scene.kajiya.samples = samples
    return columns * rows


def child(args):
    """Render the scene once with one engine; prints one JSON line after MARK."""
    import resource
    import bpy
    import addon_loader
    from references import CYCLES_MATCHED
    from kajiya_testing import read_exr
    kajiya = addon_loader.register("kajiya")
    count = build_scene(args.count, args.mesh, args.size, args.samples)
    b_scene = bpy.context.scene
    marks = {}
    if args.engine == "KAJIYA":
        import importlib
        backend = importlib.import_module(f"{kajiya.__name__}.addon.backend")
        while backend.warming():      # as in a session where the add-on was registered before F12
            time.sleep(0.02)
        marks.update(warm_s=backend._WARM.get("seconds"))
        engine_mod = importlib.import_module(f"{kajiya.__name__}.addon.engine")
        core = importlib.import_module(f"{kajiya.__name__}.engine_core")
        export_scene, render = engine_mod.export_scene, core.render

        def timed_export(*a, **kw):
            t0 = time.perf_counter()
            out = export_scene(*a, **kw)
            marks.update(export_s=time.perf_counter() - t0, triangles=out[2].n_triangles,
                         instances=out[2].n_instances, rss_after_export_mb=_rss_mb())
            return out

        def timed_render(*a, **kw):
            t0 = time.perf_counter()
            out = render(*a, **kw)
            marks.update(core_s=time.perf_counter() - t0)
            return out

        engine_mod.export_scene, core.render = timed_export, timed_render
    else:
        b_scene.render.engine = 'CYCLES'
        for key, value in CYCLES_MATCHED.items():
            if hasattr(b_scene.cycles, key):
                setattr(b_scene.cycles, key, value)
        b_scene.cycles.samples = args.samples
    b_scene.render.engine = args.engine
    settings = b_scene.render.image_settings
    settings.file_format, settings.color_depth = 'OPEN_EXR', '32'
    with tempfile.TemporaryDirectory() as tmp:
        b_scene.render.filepath = str(pathlib.Path(tmp) / "out.exr")
        b_scene.render.use_file_extension = False
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        wall = time.perf_counter() - t0
        image = read_exr(b_scene.render.filepath)[..., :3]
    print(MARK + json.dumps({
        "engine": args.engine, "count": count, "wall_s": wall, "mean": float(image.mean()),
        "rss_before_render_mb": rss_before, "self_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "blender": bpy.app.version_string, **marks}), flush=True)
    addon_loader.exit_process(0)


def _rss_mb():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


# ----------------------------------------------------------------------------------------------- in the parent
def run_child(engine, count, args):
    """(result dict or None, peak RSS in bytes from wait4, note)."""
    cmd = [sys.executable, __file__, "--child", "--engine", engine, "--count", str(count), "--mesh", args.mesh,
           "--samples", str(args.samples), "--size", str(args.size)]
    with tempfile.TemporaryFile("w+") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
        killed = []
        watchdog = threading.Thread(target=_watch, args=(proc.pid, args.max_gb * GIB, killed), daemon=True)
        watchdog.start()
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        log.seek(0)
        text = log.read()
    result = next((json.loads(line[len(MARK):]) for line in text.splitlines() if line.startswith(MARK)), None)
    note = ""
    if killed:
        note = f"killed above {args.max_gb:g} GB"
    elif result is None:
        note = f"failed (exit {proc.returncode}): " + " | ".join(text.strip().splitlines()[-3:])
    return result, usage.ru_maxrss * 1024, note


def _watch(pid, limit, killed):
    """Kill our child ``pid`` (and only it) if its resident set passes ``limit`` bytes."""
    while True:
        try:
            with open(f"/proc/{pid}/status") as fh:
                rss = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmRSS:"))
        except (OSError, StopIteration):
            return
        if rss > limit:
            killed.append(rss)
            os.kill(pid, 9)
            return
        time.sleep(0.2)


def fits_in(budget, points):
    """Largest instance count whose predicted peak fits ``budget`` bytes, from the line through the two largest
    (count, peak bytes) points; also returns the bytes per instance (the slope)."""
    (n0, m0), (n1, m1) = sorted(points)[-2:]
    slope = (m1 - m0) / (n1 - n0)
    return int((budget - (m1 - slope * n1)) / slope), slope


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", default="1000,100000,1000000")
    parser.add_argument("--meshes", default="ico,cube", help="comma-separated: ico (80 triangles), cube (12)")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--max-gb", type=float, default=10.0)
    parser.add_argument("--out", default=str(REPO / "docs" / "benchmarks" / "instancing.md"))
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--engine", default="KAJIYA", help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, default=1000, help=argparse.SUPPRESS)
    parser.add_argument("--mesh", default="ico", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(args)
    counts = [int(c) for c in args.counts.split(",")]
    started, load = time.time(), os.getloadavg()[0]
    sections, blender = [], "?"
    for mesh in args.meshes.split(","):
        args.mesh = mesh
        rows, kajiya_points, notes = [], [], []
        for count in counts:
            runs = {}
            for engine in ("KAJIYA", "CYCLES"):
                if engine == "KAJIYA" and len(kajiya_points) >= 2:    # one small run says little: the watchdog
                    predicted = _predict(kajiya_points, count)
                    if predicted > args.max_gb * GIB:
                        runs[engine] = (None, None, f"skipped: {predicted / GIB:.1f} GiB predicted")
                        notes.append(f"{count:,} instances: Kajiya not run, {predicted / GIB:.1f} GiB predicted from "
                                     f"the smaller counts (limit {args.max_gb:g} GiB on this shared machine)")
                        continue
                result, peak, note = run_child(engine, count, args)
                runs[engine] = (result, peak, note)
                print(f"{mesh} {engine} {count}: {note or json.dumps(result)}; peak {peak / GIB:.2f} GiB", flush=True)
                if result is not None:
                    blender = result["blender"]
                    if engine == "KAJIYA":
                        kajiya_points.append((result["count"], peak))
            rows.append((count, runs))
        sections.append(section(mesh, rows, kajiya_points, notes))
    text = header(args, started, load, blender) + "\n".join(sections)
    print(text)
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(args.out).write_text(text)


def _predict(points, count):
    (n0, m0), (n1, m1) = sorted(points)[-2:]
    return m1 + (m1 - m0) / (n1 - n0) * (count - n1)


def header(args, started, load, blender):
    def git(*cmd):
        try:
            return subprocess.run(["git", *cmd], cwd=REPO, capture_output=True, text=True, timeout=30).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    commit = git("rev-parse", "--short", "HEAD") or "?"
    if git("status", "--porcelain", "--untracked-files=no"):
        commit += " with local changes"
    return "\n".join([
        "# Instancing benchmark: Kajiya against Cycles, N geometry-nodes instances of a small mesh", "",
        f"Command: `python tools/bench_instancing.py --counts {args.counts} --meshes {args.meshes}` at commit "
        f"{commit}. bpy {blender}, Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} "
        f"CPUs, shared with other work (load average {load:.2f} at the start); total time "
        f"{time.time() - started:.0f} s. {args.size}x{args.size} px, {args.samples} spp, 2 threads each. "
        "**F12** = `bpy.ops.render.render(write_still=True)`: the render depsgraph's evaluation, export or sync, "
        "BVH, render, EXR. Each figure is one run in a fresh process; ratios are Kajiya / Cycles from the same "
        "run. Peak = the child process's ru_maxrss (bpy alone is about 0.3 GiB). Kajiya's export is "
        "`export_scene()`; its core time is `engine_core.render()` (BVH build, light tables, tracing). The "
        "compiled kernels are loaded from a warm cache at the add-on's registration, on a background thread "
        "(addon/backend.py), as in a session where Blender was started before F12: the child waits for that "
        "load before F12 (its time is the warm column, not in F12).", "",
        "For comparison, the exporter before bulk instancing (addon/export/mesh.py of 1ad3ab3: one NumPy product "
        "and six list appends per instance) took 26 µs per instance for 100k cubes and 30 µs for 1M cubes "
        "(30 s, 2.1 GB above bpy), 37 µs for 100k ico spheres, on bpy 5.3.1 on this machine (export_scene() "
        "on the viewport depsgraph; 4.2.23: 30-43 µs). Those scenes now take the bulk route (GeometrySet "
        "attributes); Blender 4.2 has no GeometrySet and takes the recording loop over object_instances (8 µs per "
        "instance for 1M cubes).", "", ""])


def section(mesh, rows, kajiya_points, notes):
    from bench.common import md_table
    tri = MESHES[mesh]
    table = []
    for count, runs in rows:
        k, k_peak, k_note = runs.get("KAJIYA", (None, None, "not run"))
        c, c_peak, c_note = runs.get("CYCLES", (None, None, "not run"))

        def cell(x, digits=2):
            return "—" if x is None else f"{x:.{digits}f}"
        n = (k or c or {}).get("count", count)
        table.append((
            f"{n:,}", f"{n * tri / 1e6:.2f} M", cell(k and k.get("warm_s"), 2),
            cell(k and k.get("export_s"), 2), cell(k and (k["export_s"] / k["instances"] * 1e6), 2),
            cell(k and k.get("core_s"), 1), cell(k and k["wall_s"], 1) if k else k_note,
            cell(c and c["wall_s"], 1) if c else c_note,
            cell(k["wall_s"] / c["wall_s"]) if k and c else "—",
            cell(k_peak / GIB if k else None), cell(c_peak / GIB if c else None),
            cell(k_peak / c_peak) if k and c else "—",
            f"{k['mean']:.4f} / {c['mean']:.4f}" if k and c else "—"))
    headers = ("instances", "triangles", "Kajiya warm s", "Kajiya export s", "export µs / instance", "Kajiya core s",
               "**Kajiya F12 s**", "**Cycles F12 s**", "**time ratio**", "Kajiya peak GiB", "Cycles peak GiB",
               "**memory ratio**", "mean pixel Kajiya / Cycles")
    lines = [f"## {mesh}: {tri} triangles per instance", "", md_table(headers, table)]
    if len(kajiya_points) >= 2:
        n_max, per_instance = fits_in(24 * GIB, kajiya_points)
        lines += [f"Kajiya's peak grows by {per_instance / 1024:.2f} KiB per instance ({per_instance / tri:.0f} B "
                  f"per triangle) between the two largest counts it ran: the largest scene of this mesh that fits "
                  f"in 24 GiB is about **{n_max:,} instances ({n_max * tri / 1e6:.0f} M triangles)**. Above "
                  "2^18 triangles of copies the exporter keeps the mesh placed (Scene.placements) and the compiled "
                  "backend traces the copies as Embree instances (one BVH for the mesh, an instance array for the "
                  "copies); below that, or on the NumPy core, they are written out as triangles.", ""]
    lines += [f"- {n}" for n in notes]
    return "\n".join(lines).rstrip() + "\n\n"


if __name__ == "__main__":
    main()
