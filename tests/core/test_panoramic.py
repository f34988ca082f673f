"""Panoramic cameras (engine_core/camera.py, Cycles' projections in Blender's camera axes): the directions of chosen
pixels in closed form (the image centre looks down the view axis, the edges of an equirectangular image sit at its
longitude and latitude limits, a fisheye's angle off the axis grows as its law says and stops at its circle, a
mirror ball looks back at its rim), unit and finite rays everywhere including the poles and the circle's centre; a
constant world renders exactly the world and an equirectangular camera facing +x renders an environment image back
pixel for pixel; samples outside a fisheye's circle are black; depth of field focuses on the sphere of radius f, with
Cycles' lens frame; a perspective camera's image keeps its bits."""
import dataclasses

import numpy as np
import pytest

from engine_core import Camera, Materials, RenderSettings, Scene, render
from engine_core.camera import PANORAMAS, camera_rays, generate_rays, panorama_directions
from engine_core.lights.world import build_world

from analytic_scenes import closed_box_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _pano(kind, width=64, height=32, m=None, **kw):
    return Camera(world_from_camera=np.eye(4) if m is None else m, frame=(0.0, 1.0, 0.0, 1.0), width=width,
                  height=height, panorama=kind, **kw)


def _rotation(seed=3):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = q * np.sign(np.linalg.det(q))
    m[:3, 3] = (2.0, -1.0, 0.5)
    return m


def _dirs(camera, u, v):
    d, inside = panorama_directions(camera, np.asarray(u, np.float64), np.asarray(v, np.float64))
    return d, inside


@pytest.mark.parametrize("kind", PANORAMAS)
def test_image_centre_looks_down_the_view_axis(kind):
    d, inside = _dirs(_pano(kind, fisheye_polynomial=(0.0, -0.02, 0.0, 0.0, 0.0)), [0.5], [0.5])
    assert inside.all() and np.allclose(d, [[0.0, 0.0, -1.0]], atol=1e-12)
    # through the camera's matrix: world -z of the camera, from the camera's position
    m = _rotation()
    o, dw, t_max, inside = camera_rays(_pano(kind, 1, 1, m, fisheye_polynomial=(0, -0.02, 0, 0, 0)),
                                      np.zeros(1, np.int64), np.full((1, 2), 0.5), np.zeros(3))
    assert np.allclose(dw[0], -m[:3, 2], atol=1e-6) and np.allclose(o[0], m[:3, 3], atol=1e-6) and t_max[0] > 0


def test_equirectangular_edges_are_the_longitude_and_latitude_limits():
    lat, lon = (-1.2, 0.9), (-2.5, 1.0)
    cam = _pano("EQUIRECTANGULAR", latitude_range=lat, longitude_range=lon)
    d, _ = _dirs(cam, [0.0, 1.0, 0.5, 0.5, 0.5], [0.5, 0.5, 0.0, 1.0, 0.5])
    mid_lon, mid_lat = np.mean(lon), np.mean(lat)
    # longitude turns right (+x) from the view axis, latitude up (+y)
    expect = [(np.cos(mid_lat) * np.sin(a), np.sin(mid_lat), -np.cos(mid_lat) * np.cos(a)) for a in lon]
    expect += [(np.cos(b) * np.sin(mid_lon), np.sin(b), -np.cos(b) * np.cos(mid_lon)) for b in lat]
    expect += [(np.cos(mid_lat) * np.sin(mid_lon), np.sin(mid_lat), -np.cos(mid_lat) * np.cos(mid_lon))]
    assert np.allclose(d, expect, atol=1e-12)
    full = _pano("EQUIRECTANGULAR")
    d, _ = _dirs(full, [0.25, 0.75, 0.0, 0.5, 0.5], [0.5, 0.5, 0.5, 1.0, 0.0])
    assert np.allclose(d, [[-1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0], [0, -1, 0]], atol=1e-12)


def test_pixel_centres_follow_blender_rows_top_to_bottom():
    """Pixel (col, row) at its centre: u = (col + 1/2) / W + shift_x, v = 1 - (row + 1/2) / H + shift_y."""
    cam = dataclasses.replace(_pano("EQUIRECTANGULAR", 8, 4), frame=(0.1, 1.1, -0.05, 0.95))
    pixel = np.array([0, 5, 24, 31])
    _, d, _, _ = camera_rays(cam, pixel, np.full((4, 2), 0.5), np.zeros(3))
    u = (pixel % 8 + 0.5) / 8 + 0.1
    v = 1.0 - (pixel // 8 + 0.5) / 4 - 0.05
    expect, _ = _dirs(cam, u, v)
    assert np.allclose(d, expect, atol=1e-6)
    assert d[0, 1] > 0 > d[3, 1] and d[0, 0] < 0 < d[1, 0]        # top row looks up, left column left


@pytest.mark.parametrize("kind", PANORAMAS)
def test_rays_are_unit_and_finite_everywhere(kind):
    """A dense grid including u, v = 0 and 1 exactly (the poles, the circle's rim and centre)."""
    g = np.linspace(0.0, 1.0, 101)
    u, v = (a.ravel() for a in np.meshgrid(g, g))
    cam = _pano(kind, fisheye_fov=3.6, fisheye_polynomial=(0.0, -0.05, 0.0, 0.0, 0.0))
    d, inside = _dirs(cam, u, v)
    assert np.all(np.isfinite(d)) and np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    m = _rotation()
    pixel = np.arange(64 * 32)
    o, dw, t_max, inside = camera_rays(_pano(kind, m=m, fisheye_fov=3.6,
                                             fisheye_polynomial=(0.0, -0.05, 0.0, 0.0, 0.0)),
                                       pixel, np.zeros((len(pixel), 2)), np.zeros(3))
    assert np.all(np.isfinite(o)) and np.all(np.isfinite(dw)) and np.all(np.isfinite(t_max))
    assert np.allclose(np.linalg.norm(dw.astype(np.float64), axis=1), 1.0, atol=1e-6)
    assert np.all(t_max[inside] > 0) and np.all(t_max[~inside] == 0)


def test_fisheye_laws_and_their_circles():
    r = np.linspace(0.0, 1.2, 13)
    # equidistant: theta = r fov / 2 along +x of the image (camera +x), the circle r = 1
    cam = _pano("FISHEYE_EQUIDISTANT", fisheye_fov=np.radians(200))
    d, inside = _dirs(cam, 0.5 + r / 2, np.full_like(r, 0.5))
    theta = np.arccos(np.clip(-d[:, 2], -1, 1))
    assert np.allclose(theta[r <= 1], (r * np.radians(100))[r <= 1], atol=1e-9)
    assert np.all(d[1:, 0] >= -1e-12) and np.array_equal(inside, r <= 1)
    d, _ = _dirs(cam, [0.5], [0.9])                               # above the centre: looks up
    assert d[0, 1] > 0 and abs(d[0, 0]) < 1e-12
    # equisolid: r (mm) = 2 lens sin(theta / 2) on the sensor, the circle at theta = fov / 2
    lens, fov = 8.0, np.radians(180)
    cam = _pano("FISHEYE_EQUISOLID", fisheye_lens=lens, fisheye_fov=fov, sensor=(36.0, 24.0))
    r_mm = np.linspace(0.0, 14.0, 15)
    d, inside = _dirs(cam, np.full_like(r_mm, 0.5), 0.5 - r_mm / 24.0)
    theta = np.arccos(np.clip(-d[:, 2], -1, 1))
    assert np.allclose((2 * lens * np.sin(theta / 2))[inside], r_mm[inside], atol=1e-9)
    assert np.array_equal(inside, r_mm <= 2 * lens * np.sin(fov / 4)) and np.all(d[1:, 1] <= 1e-12)
    # lens polynomial: theta = -(k0 + k1 r + ...), cut at fov / 2
    k = (0.0, -0.03, 0.0, 1e-5, 0.0)
    cam = _pano("FISHEYE_LENS_POLYNOMIAL", fisheye_polynomial=k, fisheye_fov=np.radians(120), sensor=(36.0, 24.0))
    d, inside = _dirs(cam, 0.5 + r_mm / 36.0, np.full_like(r_mm, 0.5))
    law = -(k[1] * r_mm + k[3] * r_mm ** 3)
    theta = np.arccos(np.clip(-d[:, 2], -1, 1))
    assert np.allclose(theta[inside], law[inside], atol=1e-9) and np.array_equal(inside, law <= np.radians(60))


def test_mirror_ball_reflects_the_view_ray():
    """Cycles' mirror ball: image point (a, c) is the ball's normal n = (a, c, -s), s = sqrt(1 - a^2 - c^2), and d is
    the reflection of the axis ray I = (0, 0, -1) about n, reversed (d = 2 (n.I) n - I): forward at the centre,
    backward at the rim, d.n = I.n and d in the plane of n and I."""
    a, c = np.array([0.0, 0.5, -0.3, 0.99, 0.0]), np.array([0.0, 0.0, 0.6, 0.0, -0.999])
    d, inside = _dirs(_pano("MIRRORBALL"), (a + 1) / 2, (c + 1) / 2)
    s = np.sqrt(1 - a * a - c * c)
    n = np.stack([a, c, -s], -1)
    axis = np.array([0.0, 0.0, -1.0])
    assert inside.all() and np.allclose(d[0], axis, atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", d, n), n @ axis, atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", np.cross(n, np.broadcast_to(axis, n.shape)), d), 0.0, atol=1e-12)
    assert d[3, 2] > 0.9 and d[1, 0] > 0 and d[2, 1] > 0 and d[2, 0] < 0   # the rim looks back; right is right
    assert not _dirs(_pano("MIRRORBALL"), [0.95], [0.95])[1][0]


def _empty_scene(world):
    return Scene(np.zeros((0, 3)), np.zeros((0, 3), int), np.zeros(0, int),
                 Materials(albedo=[[0.5] * 3], emission=[[0.0] * 3]), world_radiance=world)


@pytest.mark.parametrize("kind", ["EQUIRECTANGULAR", "FISHEYE_EQUISOLID", "MIRRORBALL"])
def test_constant_world_renders_exactly_the_world(kind):
    """Inside the circle every pixel is the world exactly; outside it black; on the rim the covered fraction."""
    world = [0.25, 0.5, 1.0]
    scene = _empty_scene(world)
    cam = _pano(kind, 24, 16, _rotation(), fisheye_lens=6.0)
    film, _ = render(scene, cam, RenderSettings(samples=16, max_bounces=2, seed=1))
    img = film.mean()[..., :3]
    ratio = img / np.asarray(world)
    assert np.allclose(ratio, ratio[..., :1], atol=1e-12)            # one coverage per pixel, all channels
    cover = ratio[..., 0]
    assert np.all((cover >= 0) & (cover <= 1 + 1e-12))
    if kind == "EQUIRECTANGULAR":
        assert np.all(cover == 1.0)
    else:
        assert cover.max() == 1.0 and cover.min() == 0.0               # the circle inside the frame


def test_equirectangular_camera_facing_x_renders_the_environment_back():
    """Cycles' convention: a full equirectangular camera looking along +x with +z up sees the environment image
    laid out as Blender's Environment Texture maps it, so its image is the texture: exact on a linear gradient
    (bilinear lookup of a linear function) up to the pixel's jitter mean, away from the wrapped and clamped edges."""
    w, h = 32, 16
    col, row = np.meshgrid(np.arange(w), np.arange(h))
    env = np.stack([0.1 + 0.02 * col, 0.1 + 0.03 * row, np.full((h, w), 0.5)], -1).astype(np.float64)
    scene = _empty_scene([0.0, 0.0, 0.0])
    scene.world = build_world([0.0, 0.0, 0.0], env)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0, -1, 0), (0, 0, 1), (-1, 0, 0)   # right = -y, up = +z, looking along +x
    film, _ = render(scene, _pano("EQUIRECTANGULAR", w, h, m), RenderSettings(samples=64, max_bounces=0))
    img = film.mean()[..., :3]
    inner = (slice(1, h - 1), slice(1, w - 1))
    assert np.allclose(img[inner], env[inner], atol=0.03 * 0.02 * 2 + 1e-6)
    # a mirrored or flipped image would be off by whole gradients
    assert not np.allclose(img[inner], env[:, ::-1][inner], atol=0.05)
    assert not np.allclose(img[inner], env[::-1][inner], atol=0.05)


def test_outside_the_circle_is_black_and_opaque_even_in_a_box():
    """A fisheye inside an emitting box: pixels wholly outside its circle are exactly 0 (Cycles' zero weight)."""
    scene = closed_box_scene(albedo=0.5, emission=1.0)
    cam = _pano("FISHEYE_EQUIDISTANT", 32, 16, fisheye_fov=np.pi)
    img = render(scene, cam, RenderSettings(samples=4, max_bounces=1))[0].mean()[..., :3]
    g = (np.arange(32) + 0.5) / 32 * 2 - 1, (np.arange(16) + 0.5) / 16 * 2 - 1
    x, y = np.meshgrid(*g)
    far = np.hypot(np.abs(x) - 1 / 32, np.abs(y) - 1 / 16) > 1.0 + 1e-9   # even the pixel's nearest corner
    near = np.hypot(np.abs(x) + 1 / 32, np.abs(y) + 1 / 16) < 1.0         # the whole pixel inside
    assert np.all(img[far] == 0.0) and np.all(img[near] > 0.5)


def test_clipping_is_along_the_ray():
    m = _rotation()
    cam = _pano("EQUIRECTANGULAR", 16, 8, m, clip_start=0.5, clip_end=4.0)
    pixel = np.arange(128)
    o, d, t_max, _ = camera_rays(cam, pixel, np.full((128, 2), 0.3), np.zeros(3))
    assert np.allclose(np.linalg.norm(o - m[:3, 3], axis=1), 0.5, atol=1e-5)
    assert np.allclose(t_max, 3.5)


def _cycles_lens_reference(d_cam, lens, f, mirror):
    """Cycles' panorama lens (kernel/camera/camera.h) computed in Cycles' own panorama frame and mapped back with
    the matrices of blender/camera.cpp: an independent check of the frame's handedness."""
    to_blender = np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]], float) if mirror else \
        np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0]], float)
    D = d_cam @ to_blender                                         # Blender camera -> Cycles' frame (M^T)
    U = np.array([1.0, 0, 0]) - D[:, :1] * D
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    V = np.cross(D, U)
    P = U * lens[:, :1] + V * lens[:, 1:]
    Dn = D * f - P
    Dn /= np.linalg.norm(Dn, axis=1, keepdims=True)
    return P @ to_blender.T, Dn @ to_blender.T


@pytest.mark.parametrize("kind", ["EQUIRECTANGULAR", "MIRRORBALL", "FISHEYE_EQUIDISTANT"])
def test_depth_of_field_matches_cycles_lens_frame_and_focuses_on_the_sphere(kind):
    from engine_core.camera import sample_aperture
    rng = np.random.default_rng(5)
    n = 500
    u_film = rng.uniform(0.02, 0.98, (n, 4))
    cam = _pano(kind, 1, 1, aperture_radius=0.2, focus_distance=2.5, aperture_blades=5, aperture_rotation=0.3,
                aperture_ratio=1.3, clip_start=0.0)
    o, d, _, inside = camera_rays(cam, np.zeros(n, np.int64), u_film, np.zeros(3))
    pin, _ = _dirs(cam, u_film[:, 0], 1.0 - u_film[:, 1])
    lens = 0.2 * sample_aperture(u_film[:, 2:4], 5, 0.3, 1.3)
    p_ref, d_ref = _cycles_lens_reference(pin, lens, 2.5, kind == "MIRRORBALL")
    keep = inside & (np.abs(pin[:, 2]) < 0.999)
    assert np.allclose(o[keep], p_ref[keep], atol=1e-6) and np.allclose(d[keep], d_ref[keep], atol=1e-6)
    # every lens ray of a film point passes through the pinhole ray's point at distance f (the sphere in focus)
    o64, d64 = o.astype(np.float64), d.astype(np.float64)
    t = np.einsum("ij,ij->i", pin * 2.5 - o64, d64)
    assert np.allclose((o64 + d64 * t[:, None])[keep], (pin * 2.5)[keep], atol=1e-5)
    assert np.allclose(np.linalg.norm(o64, axis=1)[keep], np.linalg.norm(lens, axis=1)[keep], atol=1e-6)


def test_perspective_cameras_keep_their_rays_bit_for_bit():
    """The new fields' defaults leave a perspective camera exactly as before: camera_rays is generate_rays."""
    cam = look_at_camera((0.0, -3.0, 0.5), (0.0, 0.0, 0.0), size=(8, 6))
    pixel = np.arange(48)
    u = np.random.default_rng(0).uniform(size=(48, 2))
    o, d, t, inside = camera_rays(cam, pixel, u, np.zeros(3))
    o2, d2, t2 = generate_rays(cam, pixel, u, np.zeros(3))
    assert inside is None and np.array_equal(o, o2) and np.array_equal(d, d2) and np.array_equal(t, t2)
    assert cam.panorama == ""
