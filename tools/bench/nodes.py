"""The cost of shader-node evaluation per hit: compiled programs of typical materials run over N hits.

    python tools/bench_nodes.py [--hits 262144] [--repeats 5] [--out docs/benchmarks/nodes.md]

Each program is what addon/export/materials.py compiles for one material (built here with the same expressions,
without Blender): an image base colour (Linear, 1024^2 texels, sRGB), that plus a roughness map and a Mix, a vertex
colour times a Math node, and a Mapping -> image chain. The hits are random points on random triangles of a mesh
with UVs (a HitContext over a SurfaceInteraction record, as the integrator builds it). Prints and writes the median
ns per hit of Program.run (best of ``repeats``), against the ~380 ns per ray NumPy shading already costs and
~54 ns per Embree ray (issue 14's measurements): the share a textured scene adds.
"""
import argparse
import pathlib
import statistics
import sys
import time
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
from engine_core.nodes import HitContext, compile_program  # noqa: E402
from engine_core.nodes import expr as E  # noqa: E402
from engine_core.nodes.textures import Image  # noqa: E402


def _hits(n, n_tri=4096, seed=1):
    rng = np.random.default_rng(seed)
    si = SimpleNamespace(p=rng.random((n, 3)), ns=np.tile([0.0, 0.0, 1.0], (n, 1)), ng=np.tile([0.0, 0.0, 1.0], (n, 1)),
                         wo=np.tile([0.0, 0.0, 1.0], (n, 1)), front=np.ones(n, bool),
                         prim=rng.integers(0, n_tri, n), b1=rng.random(n).astype(np.float32) * 0.5,
                         b2=rng.random(n).astype(np.float32) * 0.5)
    scene = SimpleNamespace(accel=SimpleNamespace(origin=np.zeros(3)),
                            attributes={"uv:": rng.random((n_tri, 3, 2)).astype(np.float32),
                                        "color:": rng.random((n_tri, 3, 4)).astype(np.float32)})
    return scene, si


def _programs():
    rng = np.random.default_rng(2)
    albedo = Image("albedo", rng.random((1024, 1024, 4)).astype(np.float32), srgb=True)
    rough = Image("rough", rng.random((512, 512, 4)).astype(np.float32), is_data=True)
    uv = E.apply("input.attribute", name="uv:", channels=3, width=3)

    def tex(image, vector=uv, interpolation='Linear'):
        return E.rgb_of(E.apply("tex.image", vector, image=image, interpolation=interpolation, extension='REPEAT',
                                unassociate=False, width=4))
    base = tex(albedo)
    mixed = E.apply("mix.color", E.as_float(tex(rough)), base, E.const((0.2, 0.1, 0.05), 3), blend_type='MULTIPLY',
                    clamp_factor=True, clamp_result=False, width=3)
    color = E.apply("input.attribute", name="color:", channels=3, width=3)
    mapped = E.apply("mapping", uv, E.const((0.1, 0.2, 0.0), 3), E.const((0.0, 0.0, 0.5), 3),
                     E.const((4.0, 4.0, 1.0), 3), vector_type='POINT', width=3)
    return {
        "image base colour (Linear)": {"albedo": base},
        "image base colour (Closest)": {"albedo": tex(albedo, interpolation='Closest')},
        "image base colour (Cubic)": {"albedo": tex(albedo, interpolation='Cubic')},
        "base + roughness map + Mix": {"albedo": mixed, "specular_alpha": E.as_float(tex(rough))},
        "vertex colour x Math": {"albedo": E.mul(color, E.apply("math", E.as_float(color), 2.0, 0.0,
                                                                  operation='POWER', use_clamp=True))},
        "Mapping -> image": {"albedo": tex(albedo, vector=mapped)},
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hits", type=int, default=1 << 18)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default="docs/benchmarks/nodes.md")
    args = parser.parse_args(argv)
    scene, si = _hits(args.hits)
    rows = []
    for name, outputs in _programs().items():
        program = compile_program(outputs)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            program.run(HitContext(scene, si))
            times.append(time.perf_counter() - t0)
        ns = min(times) / args.hits * 1e9
        rows.append((name, len(program.steps), ns, statistics.median(times) / args.hits * 1e9))
        print(f"{name:32s} {len(program.steps):3d} steps  {ns:7.1f} ns/hit (best)  {rows[-1][3]:7.1f} (median)")
    lines = ["# Shader-node evaluation per hit", "",
             f"`python tools/bench_nodes.py --hits {args.hits}`: Program.run over {args.hits:,} hits in one call "
             "(one wave's hits of one material), one process, best and median of "
             f"{args.repeats}. For scale: NumPy shading costs ~380 ns per ray and Embree ~54 ns (issue 14).", "",
             "| material program | steps | ns/hit (best) | ns/hit (median) |", "|---|---|---|---|"]
    lines += [f"| {n} | {s} | {b:.0f} | {m:.0f} |" for n, s, b, m in rows]
    pathlib.Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
