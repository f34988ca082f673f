"""Small analytic scenes as plain arrays, for core tests (no bpy)."""
import numpy as np

from engine_core import Camera, Materials, Scene


def mixed_material(**kw):
    """One Materials row with diffuse, specular, metal and glass lobes (the mixed-lobe material of the BSDF tests);
    keyword arguments replace its fields."""
    base = dict(albedo=[[0.5, 0.4, 0.3]], emission=[[0, 0, 0]], specular_tint=[[1, 1, 1]], specular_alpha=[0.2],
                specular_eta=[1.5], metal_f0=[[0.3, 0.3, 0.3]], metal_f90=[[1, 1, 1]], metal_alpha=[0.3],
                glass_tint=[[0.4, 0.4, 0.4]], glass_alpha=[0.25], glass_eta=[1.5])
    base.update(kw)
    return Materials(**base)


def uv_sphere(radius=1.0, center=(0.0, 0.0, 0.0), n_u=48, n_v=24):
    """(V, 3) positions and (T, 3) triangles of a UV sphere (pole triangles are degenerate and get dropped)."""
    theta = np.linspace(0.0, np.pi, n_v + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_u + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    idx = np.arange((n_v + 1) * (n_u + 1)).reshape(n_v + 1, n_u + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return v * radius + np.asarray(center), tri


def cube(half=1.0):
    """(8, 3) positions and (12, 3) triangles of an axis-aligned cube centered at the origin."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(tri)


def look_at_camera(eye, target, up=(0.0, 0.0, 1.0), half_width=0.4, size=(32, 32)):
    """A Camera at ``eye`` looking at ``target`` with image-plane half extent ``half_width`` at z = -1."""
    eye, target, up = (np.asarray(x, np.float64) for x in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross((0.0, 1.0, 0.0), back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    w, h = size
    hh = half_width * h / w
    return Camera(world_from_camera=m, frame=(-half_width, half_width, -hh, hh), width=w, height=h)


def furnace_scene(albedo=0.8, world=1.0):
    v, t = uv_sphere()
    mats = Materials(albedo=[[albedo] * 3], emission=[[0.0] * 3])
    return Scene(v, t, np.zeros(len(t), int), mats, world_radiance=[world] * 3)


def closed_box_scene(albedo=0.8, emission=0.2):
    """A closed cube, every face Lambertian ``albedo`` and emitting ``emission``; the camera goes inside."""
    v, t = cube(1.0)
    mats = Materials(albedo=[[albedo] * 3], emission=[[emission] * 3])
    return Scene(v, t, np.zeros(len(t), int), mats, world_radiance=[0.0] * 3)


def floor_and_light_scene(albedo=0.8, radiance=10.0, light_half=0.1, height=1.0):
    """A 4x4 m Lambertian floor at z = 0 under a small emissive square at ``height``, facing down; black world."""
    v = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0],
                  [-light_half, -light_half, height], [light_half, -light_half, height],
                  [light_half, light_half, height], [-light_half, light_half, height]], np.float64)
    t = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]])
    mats = Materials(albedo=[[albedo] * 3, [0.0] * 3], emission=[[0.0] * 3, [radiance] * 3])
    return Scene(v, t, np.array([0, 0, 1, 1]), mats, world_radiance=[0.0] * 3)


def veach_scene(alphas=(0.005, 0.03, 0.1, 0.3), sizes=(0.03, 0.1, 0.3, 0.8), eye=(0.0, -4.0, 2.5)):
    """Veach's MIS scene: glossy (GGX metal, F = 0.9) plates of increasing roughness, each tilted to mirror a row
    of square emitters of increasing size and equal power toward the camera at ``eye``; black world."""
    verts, tris, mat_idx = [], [], []
    eye = np.asarray(eye, np.float64)
    light_center = np.array([0.0, 2.5, 2.5])

    def quad(center, a, b, m):
        base = len(verts)
        verts.extend([center - a - b, center + a - b, center + a + b, center - a + b])
        tris.extend([(base, base + 1, base + 2), (base, base + 2, base + 3)])
        mat_idx.extend([m, m])

    def unit(v):
        return v / np.linalg.norm(v)

    x_axis = np.array([1.0, 0.0, 0.0])
    for i in range(len(alphas)):
        c = np.array([0.0, -0.6 + 0.45 * i, 0.0])
        n = unit(unit(eye - c) + unit(light_center - c))      # mirrors the light row into the camera
        quad(c, 2.0 * x_axis, 0.19 * unit(np.cross(n, x_axis)), i)
    for j, size in enumerate(sizes):
        c = np.array([-1.5 + j, 2.5, 2.5])
        n = unit(np.array([0.0, 0.0, 0.0]) - c)               # faces the plates
        a = 0.5 * size * unit(np.cross(n, x_axis))
        quad(c, 0.5 * size * x_axis, a, len(alphas) + j)
    m = len(alphas) + len(sizes)
    emission = np.zeros((m, 3))
    for j, size in enumerate(sizes):
        emission[len(alphas) + j] = 0.2 / (size * size)
    metal = np.zeros((m, 3))
    metal[:len(alphas)] = 0.9
    metal_alpha = np.full(m, 0.25)
    metal_alpha[:len(alphas)] = alphas
    mats = Materials(albedo=np.zeros((m, 3)), emission=emission, metal_f0=metal, metal_f90=metal,
                     metal_alpha=metal_alpha)
    return Scene(np.array(verts, np.float64), np.array(tris), np.array(mat_idx), mats, world_radiance=[0, 0, 0])
