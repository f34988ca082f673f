"""Measure Cycles' microfiber sheen through bpy and fit the LTC table of engine_core/bsdfs/sheen.py.

    .venv/blender-5.3/bin/python tools/make_sheen_table.py   -> engine_core/bsdfs/sheen_ltc.npz (~2 min, 2 cores)

Provenance: the table is MEASURED from the Cycles of the bpy this runs under (Blender's Sheen BSDF node,
distribution Microfiber, color white), not copied from Cycles' source and not derived from the paper's volumetric
model. Cycles' sheen (Zeltner, Burley, Chiang 2022) is, per view cosine mu = cos θo and roughness r,

    f(wo, wi) cos θi = A(mu, r) D(wi; a(mu, r), b(mu, r))                                          [sr⁻¹]
    D(w) = z a² / (π ((a x + b z)² + (a y)² + z²)²)    (x along wo's tangent projection, z the normal, |w| = 1)

an isotropic linearly transformed cosine (D integrates to 1 over the hemisphere) times the lobe's albedo A. The
three functions a, b, A are bilinear on a uniform 32 x 32 grid over mu in [0, 1] and r in [0, 1]; roughness is
clamped to [1e-3, 1]. Under a sun of angle 0 (a delta light) with direct light only (max_bounces 0), no shadow
rays (the spheres cast none) and a box filter of width 0.01 pixel (each pixel samples its center), every sphere
pixel is exactly E A(mu) D(wi) with E the sun's strength: no Monte Carlo noise at 1 spp. The scene: 32 spheres,
one per roughness node r_j = j/31 (j = 0 measured at Cycles' clamp 1e-3 and unmixed), seen by an orthographic
camera, lit by one sun per render at polar angles 0..170 degrees from the view axis (a sphere shows every normal,
so the sun's azimuth adds nothing). The Normal pass gives each pixel's shading normal.

For each roughness, the 96 unknowns (a, b, A at the 32 mu nodes) are fitted to all its pixels at once by
Levenberg-Marquardt on the bilinear model, so each node is set by the pixels whose mu lie in its two cells.
The script prints the relative RMS residual per roughness (what the fit does not explain) and stores it.
"""
import math
import pathlib
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
OUT = REPO / "engine_core" / "bsdfs" / "sheen_ltc.npz"
N = 32                                    # table nodes in mu and in roughness
COLS, ROWS, PX = 8, 4, 64                 # sphere grid and pixels per sphere cell
SUN_POLAR = np.arange(0, 180, 10)         # degrees from the view axis
R_MIN = 1e-3                              # Cycles clamps the sheen roughness to [1e-3, 1]


def _scene(b):
    b.ops.wm.read_homefile(use_empty=True)
    scene = b.context.scene
    scene.render.engine = 'CYCLES'
    scene.render.resolution_x, scene.render.resolution_y = COLS * PX, ROWS * PX
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.view_settings.view_transform = 'Standard'
    c = scene.cycles
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = 'CPU', 1, False, False
    c.max_bounces, c.pixel_filter_type, c.filter_width = 0, 'BOX', 0.01
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    scene.view_layers[0].use_pass_normal = True
    world = b.data.worlds.new("black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    b.ops.mesh.primitive_uv_sphere_add(segments=192, ring_count=96, radius=1.0)
    proto = b.context.active_object
    proto.data.shade_smooth()
    roughness = [R_MIN] + [j / (N - 1) for j in range(1, N)]
    for j, r in enumerate(roughness):
        obj = proto if j == 0 else proto.copy()
        if j:
            obj.data = proto.data.copy()
            scene.collection.objects.link(obj)
        obj.location = (2.0 * (j % COLS) - COLS + 1.0, -(2.0 * (j // COLS) - ROWS + 1.0), 0.0)
        obj.visible_shadow = False
        mat = b.data.materials.new(f"sheen{j}")
        mat.use_nodes = True
        nodes = mat.node_tree.nodes
        nodes.remove(nodes["Principled BSDF"])
        sheen = nodes.new("ShaderNodeBsdfSheen")
        sheen.distribution = 'MICROFIBER'
        sheen.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        sheen.inputs["Roughness"].default_value = r
        mat.node_tree.links.new(sheen.outputs[0], nodes["Material Output"].inputs["Surface"])
        if len(obj.data.materials):                 # a copy of the first sphere's mesh carries its slot
            obj.data.materials[0] = mat
        else:
            obj.data.materials.append(mat)
    cam_data = b.data.cameras.new("cam")
    cam_data.type, cam_data.ortho_scale = 'ORTHO', 2.0 * COLS
    cam = b.data.objects.new("cam", cam_data)
    cam.location = (0.0, 0.0, 10.0)                  # looking down -z: the view direction is +z everywhere
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = b.data.lights.new("sun", 'SUN')
    sun.energy, sun.angle = 1.0, 0.0
    sun_obj = b.data.objects.new("sun", sun)
    scene.collection.objects.link(sun_obj)
    return scene, sun_obj, np.array(roughness)


def _read(path):
    import OpenEXR
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = {}
        for part in f.parts:
            ch.update(part.channels)
    def get(suffix):
        (key,) = [k for k in ch if k.endswith(suffix)]
        return np.asarray(ch[key].pixels, np.float64)
    rgb = np.stack([get("Combined.R"), get("Combined.G"), get("Combined.B")], -1)
    alpha = get("Combined.A")
    normal = np.stack([get("Normal.X"), get("Normal.Y"), get("Normal.Z")], -1)
    return rgb, alpha, normal


def measure():
    """Per roughness node j: (mu (n,), local light (n, 3), value (n,)) of every sphere pixel of every render."""
    import bpy
    scene, sun, roughness = _scene(bpy)
    data = [[] for _ in range(N)]
    tmp = pathlib.Path(tempfile.mkdtemp())
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = 'MULTI_LAYER_IMAGE'
    else:
        settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.use_file_extension = False
    cell = np.arange(COLS * ROWS)
    for polar in SUN_POLAR:
        t = math.radians(polar)
        light = np.array([math.sin(t), 0.0, math.cos(t)])       # toward the sun
        sun.rotation_euler = (0.0, t, 0.0)                        # the sun shines along its -z
        scene.render.filepath = str(tmp / f"sun{polar}.exr")
        bpy.ops.render.render(write_still=True)
        rgb, alpha, n = _read(tmp / f"sun{polar}.exr")
        H, W = alpha.shape
        yy, xx = np.mgrid[0:H, 0:W]
        j = (yy // PX) * COLS + (xx // PX)                       # rows top to bottom, as the spheres are laid out
        ok = (alpha > 0.999) & (np.linalg.norm(n, axis=-1) > 0.5)
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
        mu = n[..., 2]
        tang = np.stack([-n[..., 0] * mu, -n[..., 1] * mu, 1.0 - mu * mu], -1)   # v - n (n.v), v = +z
        tl = np.linalg.norm(tang, axis=-1, keepdims=True)
        ok &= tl[..., 0] > 1e-3
        T = tang / np.maximum(tl, 1e-12)
        B = np.cross(n, T)
        local = np.stack([T @ light, B @ light, n @ light], -1)
        value = rgb.mean(axis=-1)                                # white sheen: the channels agree
        for k in cell:
            sel = ok & (j == k)
            data[k].append((mu[sel], local[sel], value[sel]))
    out = []
    for k in range(N):
        mu, local, value = (np.concatenate([d[i] for d in data[k]]) for i in range(3))
        out.append((mu, local, value))
    return out, roughness


def ltc(local, a, b):
    """D(w) of the isotropic LTC (see the module docstring), 0 below the horizon."""
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    L2 = (a * x + b * z) ** 2 + (a * y) ** 2 + z * z
    return np.where(z > 0.0, z * a * a / (np.pi * np.maximum(L2, 1e-300) ** 2), 0.0)


def fit(mu, local, value, start=None, iters=300):
    """(a, b, A) (N,) at the mu nodes, bilinear in mu, by Levenberg-Marquardt from ``start`` (the neighbouring
    roughness's solution, or a cosine lobe); and the relative RMS residual."""
    t = np.clip(mu, 0.0, 1.0) * (N - 1)
    i = np.minimum(t.astype(np.int64), N - 2)
    f = t - i
    n = len(mu)
    W = np.zeros((n, N))
    W[np.arange(n), i], W[np.arange(n), i + 1] = 1.0 - f, f
    p = np.concatenate([np.ones(N), np.zeros(N), np.full(N, max(value.mean() * np.pi, 1e-3))])
    # an initial A from the cosine-lobe estimate per node, so that the Gauss-Newton steps start near the answer
    cos_est = np.where(local[:, 2] > 0, local[:, 2] / np.pi, 0.0)
    p[2 * N:] = np.maximum(np.linalg.lstsq(W * cos_est[:, None], value, rcond=None)[0], 1e-4)
    if start is not None:
        p = np.concatenate(start)

    def model(p):
        a, b, A = W @ p[:N], W @ p[N:2 * N], W @ p[2 * N:]
        return A * ltc(local, a, b), a, b, A

    lam = 1e-3
    pred, a, b, A = model(p)
    cost = np.sum((pred - value) ** 2)
    for _ in range(iters):
        h = 1e-6
        dDa = (ltc(local, a + h, b) - ltc(local, a - h, b)) / (2 * h)
        dDb = (ltc(local, a, b + h) - ltc(local, a, b - h)) / (2 * h)
        J = np.concatenate([W * (A * dDa)[:, None], W * (A * dDb)[:, None], W * ltc(local, a, b)[:, None]], 1)
        g = J.T @ (value - pred)
        H = J.T @ J
        improved = False
        for _ in range(10):
            step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), g)
            q = p + step
            q[:N] = np.maximum(q[:N], 1e-4)
            q[2 * N:] = np.maximum(q[2 * N:], 0.0)
            pq, aq, bq, Aq = model(q)
            cq = np.sum((pq - value) ** 2)
            if cq < cost:
                p, pred, a, b, A, lam = q, pq, aq, bq, Aq, max(lam / 3, 1e-9)
                improved = cost - cq > 1e-12 * cost
                cost = cq
                break
            lam *= 4
        if not improved:
            break
    rel = math.sqrt(cost / max(np.sum(value ** 2), 1e-300))
    return p[:N], p[N:2 * N], p[2 * N:], rel


def main():
    t0 = time.time()
    data, roughness = measure()
    print(f"measured {sum(len(d[0]) for d in data)} pixels in {time.time() - t0:.0f} s", flush=True)
    a, b, A, rel = (np.zeros((N, N)) for _ in range(4))
    rel = np.zeros(N)
    start = None
    for j in reversed(range(N)):            # from rough to smooth, each fit starting from its rough neighbour's
        a[:, j], b[:, j], A[:, j], rel[j] = fit(*data[j], start=start)
        start = (a[:, j], b[:, j], A[:, j])
        low = data[j][0] < 1.0 / (N - 1)
        print(f"r {roughness[j]:.3f}: {len(data[j][0])} px, relative RMS residual {rel[j]:.2e}, "
              f"A(mu=1) {A[-1, j]:.4f} A(mu=0) {A[0, j]:.4f} ({low.sum()} px below mu 1/31)", flush=True)
    # mu nodes whose cells hold (almost) no pixels (the grazing one: a sphere shows mu < 1/31 on 0.1 % of its
    # disc, and the silhouette pixels of the tessellated sphere miss it) are extrapolated linearly from the next two
    mu_all = np.concatenate([d[0] for d in data])
    count = np.bincount(np.minimum((np.clip(mu_all, 0, 1) * (N - 1)).astype(int), N - 2), minlength=N - 1)
    for i in range(N - 1):
        if count[i] < 20 * N:
            assert i == 0, f"mu cell {i} has only {count[i]} pixels"
            for table, floor in ((a, 1e-4), (b, -np.inf), (A, 0.0)):
                table[0] = np.maximum(2.0 * table[1] - table[2], floor)
            print(f"mu node 0 extrapolated ({count[0]} pixels in its cell)")
    # node 0 was measured at r = 1e-3, which Cycles' bilinear lookup mixes from nodes 0 and 1: unmix it
    w = R_MIN * (N - 1)
    for table in (a, b, A):
        table[:, 0] = (table[:, 0] - w * table[:, 1]) / (1.0 - w)
    np.savez_compressed(OUT, a=a, b=b, albedo=A, fit_rel_rms=rel, mu=np.linspace(0, 1, N),
                        roughness=np.linspace(0, 1, N),
                        provenance=np.array("measured from Cycles' Sheen BSDF (Microfiber) by "
                                            "tools/make_sheen_table.py; bpy " + _bpy_version()))
    print(f"wrote {OUT} in {time.time() - t0:.0f} s")


def _bpy_version():
    import bpy
    return bpy.app.version_string


if __name__ == "__main__":
    sys.exit(main())
