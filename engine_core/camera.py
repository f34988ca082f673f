"""Primary rays: the pinhole camera, Cycles' thin lens (depth of field) and the box pixel filter.

Pixel (i, j) covers [i, i+1) x [j, j+1) in raster space, j = 0 at the top row. A box filter of width one pixel
means each sample lands uniformly in its own pixel and the pixel value is the plain mean of its samples.

Depth of field is Cycles' thin lens. The lens is the aperture shape A (a disk, or a regular polygon of
``aperture_blades`` sides) of radius R = ``aperture_radius`` centred on the camera in its x, y plane, and the plane in
focus is z = -f, f = ``focus_distance`` along the view axis. A film sample picks the point p_f where the pinhole ray
through it meets that plane; a lens point p_l, uniform on A (pdf 1 / area(A) per m²), starts the ray toward p_f.
Every lens point of one film position meets at p_f: what lies in the plane z = -f is sharp, what lies at depth z
is spread over R |1/f - 1/z| (image-plane units) times the aperture's shape. Cycles' camera rays carry weight 1
whatever the aperture's area (no exposure change with the f-stop); so do ours.
"""
import numpy as np

from .sampling.sampler import DIM_LENS
from .sampling.warps import sample_concentric_disk
from .vec import dot, normalize



def rotate(v, m):
    """(N, 3) rows v turned by the 3x3 block of the 4x4 matrix m (v @ m[:3, :3].T), in einsum's own loop: a
    matrix product would call BLAS, whose thread pool then spins on every core the render's workers need."""
    return np.einsum("ij,kj->ik", v, m[:3, :3])


def camera_rays(camera, pixel, u_film, origin):
    """generate_rays' (o, d, t_max) and ``inside``: (N,) bool, False for the samples a panoramic camera gives zero
    weight (outside a fisheye's or mirror ball's image circle: Cycles renders them black), or None (all count)."""
    if camera.panorama:
        return _panorama_rays(camera, *_film_position(camera, pixel, u_film), u_film, origin)
    return (*generate_rays(camera, pixel, u_film, origin), None)


def _film_position(camera, pixel, u_film):
    """Film coordinates (x, y) of the samples: the image plane at z = -1 (pinhole), meters (orthographic), or the
    panorama's unit square (panoramas; y up)."""
    x0, x1, y0, y1 = camera.frame
    col = (pixel % camera.width).astype(np.float64) + u_film[:, 0]
    row = (pixel // camera.width).astype(np.float64) + u_film[:, 1]
    return x0 + (x1 - x0) * (col / camera.width), y1 - (y1 - y0) * (row / camera.height)


def generate_rays(camera, pixel, u_film, origin):
    """Rays through film positions; returns (o, d, t_max).

    pixel: (N,) int pixel index (row-major from the top-left); u_film: (N, 2) uniform jitter inside the pixel, or
    (N, 4): that jitter and the lens sample (u, v) of a camera with depth of field (camera_sample);
    origin: (3,) world position of the accelerator's rebased frame. o, d: (N, 3) float32, d of unit length;
    t_max: (N,) float32. Blender measures clip_start/clip_end along the view axis; since Embree's tnear is fixed at
    0 the origin is moved to the near plane and t_max shortened to end at the far plane.
    """
    if camera.panorama:
        return camera_rays(camera, pixel, u_film, origin)[:3]
    x0, x1, y0, y1 = camera.frame
    col = (pixel % camera.width).astype(np.float64) + u_film[:, 0]
    row = (pixel // camera.width).astype(np.float64) + u_film[:, 1]
    x = x0 + (x1 - x0) * (col / camera.width)
    y = y1 - (y1 - y0) * (row / camera.height)
    m = np.asarray(camera.world_from_camera, np.float64)
    if camera.has_dof and u_film.shape[1] >= 4:
        p_lens = camera.aperture_radius * sample_aperture(u_film[:, 2:4], camera.aperture_blades,
                                                          camera.aperture_rotation, camera.aperture_ratio)
        return _thin_lens_rays(camera, x, y, p_lens, m, origin)
    if camera.orthographic:
        start = rotate(np.stack([x, y, np.zeros_like(x)], axis=-1), m) + (m[:3, 3] - np.asarray(origin))
        d = np.broadcast_to(normalize(-m[:3, 2][None, :]), start.shape)
        t_max = np.full(len(x), min(camera.clip_end - camera.clip_start, 3.0e38))
        o = start + d * camera.clip_start
        return o.astype(np.float32), np.ascontiguousarray(d, np.float32), t_max.astype(np.float32)
    local = np.stack([x, y, -np.ones_like(x)], axis=-1)
    cos_axis = 1.0 / np.sqrt(dot(local, local))            # cosine between the ray and the view axis
    d = rotate(local, m) * cos_axis[:, None]
    d = normalize(d)
    t_min = camera.clip_start / cos_axis
    t_max = np.minimum(camera.clip_end / cos_axis - t_min, 3.0e38)
    o = (m[:3, 3] - np.asarray(origin, np.float64)) + d * t_min[:, None]
    return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32)


def ray_cones(camera, pixel, u_film):
    """Cycles' compact ray differentials of camera rays: (width, spread), each (N,) float64, so that a ray's
    footprint (m) at distance t from its origin is width + spread t (kernel/camera/camera.h, util/differential.h).

    spread = (|D(x + 1) - D| + |D(y + 1) - D|) / 2, the change of the unit direction D over one pixel in x and in y
    (radians per meter travelled); width is the footprint where the ray starts: spread times the distance from the
    pinhole to the near clip (perspective), or the pixel's size in meters (orthographic, whose spread is 0).
    Depth of field takes the pinhole's values (Cycles derives its lens rays' differentials from them as well, to
    first order). Footprints feed the Bump node's finite differences (nodes/vectors.py)."""
    x0, x1, y0, y1 = camera.frame
    n = len(pixel)
    if camera.panorama:
        u_film = np.asarray(u_film)[:, :2]
        d = panorama_directions(camera, *_film_position(camera, pixel, u_film))[0]
        dx = panorama_directions(camera, *_film_position(camera, pixel, u_film + np.array([1.0, 0.0])))[0]
        dy = panorama_directions(camera, *_film_position(camera, pixel, u_film + np.array([0.0, 1.0])))[0]
        return np.zeros(n), 0.5 * (_length(dx - d) + _length(dy - d))
    step_x, step_y = abs(x1 - x0) / camera.width, abs(y1 - y0) / camera.height
    if camera.orthographic:
        return np.full(n, 0.5 * (step_x + step_y)), np.zeros(n)
    x, y = _film_position(camera, pixel, np.asarray(u_film)[:, :2])
    local = np.stack([x, y, -np.ones(n)], axis=-1)
    d = normalize(local)
    spread = 0.5 * (_length(normalize(local + np.array([step_x, 0.0, 0.0])) - d)
                    + _length(normalize(local + np.array([0.0, step_y, 0.0])) - d))
    return spread * camera.clip_start * np.sqrt(dot(local, local)), spread


def _length(v):
    return np.sqrt(dot(v, v))


def _thin_lens_rays(camera, x, y, p_lens, m, origin):
    """Rays from lens points p_lens (N, 2) m, camera x, y, through the film positions' points in focus.

    Perspective: p_f = f (x, y, -1), d = normalize(p_f - p_l). Orthographic (Cycles): the film point s = (x, y, 0)
    is shifted by the lens point and aimed at s + (0, 0, -f), so d = normalize((-p_l, -f)). The near clip plane is
    kept where Cycles keeps it: perspective rays start at t = clip_start / cos(pinhole ray, axis) and end at
    (clip_end - clip_start) / cos(pinhole ray, axis) further on (the lens ray's own cosine differs from the pinhole
    ray's by O(R / f)); orthographic rays start on the plane z = -clip_start and run clip_end - clip_start.
    A focus distance below 1e-5 m is raised to it (Cycles' clamp), so d stays finite.
    """
    f = max(float(camera.focus_distance), 1e-5)
    n = len(x)
    lens = np.stack([p_lens[:, 0], p_lens[:, 1], np.zeros(n)], axis=-1)          # (N, 3) camera space, m
    base = m[:3, 3] - np.asarray(origin, np.float64)
    if camera.orthographic:
        d_cam = normalize(np.stack([-p_lens[:, 0], -p_lens[:, 1], np.full(n, -f)], axis=-1))
        start = np.stack([x, y, np.zeros(n)], axis=-1) + lens
        d = normalize(rotate(d_cam, m))
        o = rotate(start, m) + base + d * (camera.clip_start / -d_cam[:, 2])[:, None]
        t_max = np.full(n, min(camera.clip_end - camera.clip_start, 3.0e38))
        return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32)
    local = np.stack([x, y, -np.ones(n)], axis=-1)
    cos_axis = 1.0 / np.sqrt(dot(local, local))            # cosine between the pinhole ray and the view axis
    d = normalize(rotate(local * f - lens, m))
    t_min = camera.clip_start / cos_axis
    t_max = np.minimum(camera.clip_end / cos_axis - t_min, 3.0e38)
    o = base + rotate(lens, m) + d * t_min[:, None]
    return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32)


PANORAMAS = ("EQUIRECTANGULAR", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "MIRRORBALL",
             "EQUIANGULAR_CUBEMAP_FACE", "FISHEYE_LENS_POLYNOMIAL", "CENTRAL_CYLINDRICAL")


def panorama_directions(camera, u, v):
    """Cycles' panoramic projections (kernel/camera/projection.h), written in Blender's camera axes (x right, y up,
    the view axis -z): (N, 3) float64 unit directions of the image coordinates u, v ((0, 0) the bottom-left corner
    of the unshifted image, (1, 1) the top right), and (N,) bool, False outside the image circle.

        EQUIRECTANGULAR   longitude lon = lerp(longitude_range, u) (positive to the right), latitude
                          lat = lerp(latitude_range, v): d = (cos lat sin lon, sin lat, -cos lat cos lon)
        FISHEYE_*         a point (x, y) of the image at r = |(x, y)| from its centre looks theta off the view
                          axis toward (x, y): d = (sin theta (x, y) / r, -cos theta). EQUIDISTANT: (x, y) =
                          2 (u, v) - 1 (the circle fills the frame, an ellipse if it is not square), theta =
                          r fov / 2, r <= 1. EQUISOLID: (x, y) = (u - 1/2, v - 1/2) x sensor (mm), theta =
                          2 asin(r / 2 lens), r <= 2 lens sin(fov / 4). LENS_POLYNOMIAL: the same (x, y), theta =
                          -(k0 + k1 r + ... + k4 r^4), |theta| <= fov / 2.
        MIRRORBALL        (a, c) = 2 (u, v) - 1 on a unit ball seen from the front, s = sqrt(1 - a^2 - c^2):
                          the reflection d = (2 s a, 2 s c, 1 - 2 s^2): forward at the centre, backward at the rim
        EQUIANGULAR_CUBEMAP_FACE  d ~ (tan(pi/2 (u - 1/2)), tan(pi/2 (v - 1/2)), -1)
        CENTRAL_CYLINDRICAL       angle t = lerp(range[0:2], u), height h = lerp(range[2:4], v) (per radius):
                                  d ~ (sin t, h, -cos t)
    """
    kind = camera.panorama
    n = len(u)
    inside = np.ones(n, bool)
    if kind == "EQUIRECTANGULAR":
        lon = camera.longitude_range[0] + (camera.longitude_range[1] - camera.longitude_range[0]) * u
        lat = camera.latitude_range[0] + (camera.latitude_range[1] - camera.latitude_range[0]) * v
        cos_lat = np.cos(lat)
        return np.stack([cos_lat * np.sin(lon), np.sin(lat), -cos_lat * np.cos(lon)], axis=-1), inside
    if kind == "MIRRORBALL":
        a, c = 2.0 * u - 1.0, 2.0 * v - 1.0
        q = a * a + c * c
        inside = q <= 1.0
        s = np.sqrt(np.maximum(1.0 - q, 0.0))                   # the ball's normal is (a, c, s) toward the viewer
        return normalize(np.stack([2.0 * s * a, 2.0 * s * c, 1.0 - 2.0 * s * s], axis=-1)), inside
    if kind == "EQUIANGULAR_CUBEMAP_FACE":
        d = np.stack([np.tan(0.5 * np.pi * (u - 0.5)), np.tan(0.5 * np.pi * (v - 0.5)), -np.ones(n)], axis=-1)
        return normalize(d), inside
    if kind == "CENTRAL_CYLINDRICAL":
        t0, t1, h0, h1 = camera.cylindrical_range
        t, h = t0 + (t1 - t0) * u, h0 + (h1 - h0) * v
        return normalize(np.stack([np.sin(t), h, -np.cos(t)], axis=-1)), inside
    fov = float(camera.fisheye_fov)
    if kind == "FISHEYE_EQUIDISTANT":
        x, y = 2.0 * u - 1.0, 2.0 * v - 1.0
        r = np.hypot(x, y)
        inside, theta = r <= 1.0, r * (0.5 * fov)
    elif kind in ("FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL"):
        x, y = (u - 0.5) * camera.sensor[0], (v - 0.5) * camera.sensor[1]
        r = np.hypot(x, y)
        if kind == "FISHEYE_EQUISOLID":
            lens = max(float(camera.fisheye_lens), 1e-6)
            inside = r <= 2.0 * lens * np.sin(0.25 * fov)
            theta = 2.0 * np.arcsin(np.clip(r / (2.0 * lens), 0.0, 1.0))
        else:
            k = [float(c) for c in camera.fisheye_polynomial]
            theta = -(k[0] + r * (k[1] + r * (k[2] + r * (k[3] + r * k[4]))))
            inside = np.abs(theta) <= 0.5 * fov
    else:
        raise ValueError(f"unknown panorama type {kind!r}: one of {', '.join(PANORAMAS)}")
    safe_r = np.where(r > 0.0, r, 1.0)
    cos_phi, sin_phi = np.where(r > 0.0, x / safe_r, 0.0), np.where(r > 0.0, y / safe_r, 1.0)   # Cycles' r = 0
    sin_theta = np.sin(theta)
    return np.stack([cos_phi * sin_theta, sin_phi * sin_theta, -np.cos(theta)], axis=-1), inside


def _panorama_rays(camera, u, v, u_film, origin):
    """(o, d, t_max, inside) of a panoramic camera, as Cycles makes them (kernel/camera/camera.h).

    Rays start at the camera and are clipped along the ray, not the view axis: o moves clip_start along d and t_max
    is clip_end - clip_start. Samples outside the image circle get a valid ray with t_max 0 and inside False (the
    renderer gives them zero weight). Depth of field as Cycles': the lens point p_l = U l_x + V l_y lies on the
    plane through the camera perpendicular to the pinhole direction D, U along the projection's reference axis
    (the view axis; camera x for the mirror ball) made perpendicular to D, V = D x U (x U x D for the mirror ball,
    whose camera frame Cycles mirrors), and the ray aims at the point f D on the sphere of radius f in focus.
    """
    m = np.asarray(camera.world_from_camera, np.float64)
    d_cam, inside = panorama_directions(camera, u, v)
    n = len(u)
    d_cam = np.where(inside[:, None], d_cam, np.array([0.0, 0.0, -1.0]))
    p_cam = np.zeros((n, 3))
    if camera.has_dof and u_film.shape[1] >= 4:
        lens = camera.aperture_radius * sample_aperture(u_film[:, 2:4], camera.aperture_blades,
                                                        camera.aperture_rotation, camera.aperture_ratio)
        mirror = camera.panorama == "MIRRORBALL"
        axis = np.array([1.0, 0.0, 0.0]) if mirror else np.array([0.0, 0.0, -1.0])
        U = axis[None, :] - (d_cam @ axis)[:, None] * d_cam
        degenerate = dot(U, U) < 1e-24                       # D along the axis (Cycles divides by zero there)
        U = np.where(degenerate[:, None], np.array([0.0, 1.0, 0.0]) if not mirror else np.array([0.0, 0.0, 1.0]), U)
        U = normalize(U)
        V = np.cross(d_cam, U) * (-1.0 if mirror else 1.0)
        p_cam = U * lens[:, 0:1] + V * lens[:, 1:2]
        f = max(float(camera.focus_distance), 1e-5)
        d_cam = normalize(d_cam * f - p_cam)
    d = normalize(rotate(d_cam, m))
    o = (m[:3, 3] - np.asarray(origin, np.float64)) + rotate(p_cam, m) + d * camera.clip_start
    t_max = np.where(inside, min(camera.clip_end - camera.clip_start, 3.0e38), 0.0)
    return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32), inside


def sample_aperture(u, blades=0, rotation=0.0, ratio=1.0):
    """A uniform point on the unit aperture: (N, 2) float64, camera x, y (multiply by the lens radius for meters).

    u: (N, 2) uniform in [0, 1). blades < 3: the unit disk by the Shirley-Chiu concentric map (area-preserving).
    blades = n >= 3: the regular n-gon of circumradius 1 with vertices at angles rotation + (2k + 1) pi / n
    (Cycles' orientation), as a fan of n triangles (0, v_k, v_k+1): u_x picks the triangle k = floor(n u_x) and
    is reused as the remainder s = n u_x - k; the point sqrt(s) lerp(v_k, v_k+1, u_y) is uniform on it (the
    triangle's width grows linearly with the distance from its apex). ratio: x is divided by it (anamorphic).
    The density is aperture_pdf() per unit area whatever the branch; u = 0 gives finite points.
    """
    u = np.asarray(u, np.float64)
    if blades < 3:
        p = sample_concentric_disk(u)
    else:
        scaled = u[:, 0] * blades
        k = np.minimum(np.floor(scaled), blades - 1)
        s = np.sqrt(np.clip(scaled - k, 0.0, 1.0))
        a0 = rotation + (2.0 * k + 1.0) * np.pi / blades                   # vertex v_k
        a1 = a0 + 2.0 * np.pi / blades                                      # vertex v_k+1
        t = u[:, 1]
        p = s[:, None] * np.stack([(1.0 - t) * np.cos(a0) + t * np.cos(a1),
                                   (1.0 - t) * np.sin(a0) + t * np.sin(a1)], axis=-1)
    if ratio != 1.0:
        p[:, 0] /= ratio
    return p


def aperture_area(blades=0, ratio=1.0):
    """Area of the unit aperture of sample_aperture: pi / ratio (disk) or (n / 2) sin(2 pi / n) / ratio (n-gon)."""
    area = np.pi if blades < 3 else 0.5 * blades * np.sin(2.0 * np.pi / blades)
    return area / ratio


def aperture_pdf(blades=0, ratio=1.0):
    """Density of sample_aperture on the unit aperture, per unit area: 1 / aperture_area (0 outside it)."""
    return 1.0 / aperture_area(blades, ratio)


def film_jitter(sampler, keys):
    """Dimensions 0 and 1 of every path: the position inside the pixel (box filter)."""
    return sampler.get2d(keys, 0)


def camera_sample(sampler, keys, camera):
    """The camera's sample dimensions for generate_rays: (N, 2) film jitter, or (N, 4) film jitter and lens (u, v).

    The lens pair (sampler.DIM_LENS) is drawn only when the camera has an aperture, so a pinhole camera's
    dimensions, and so its image, are the same bit for bit as without depth of field support.
    """
    u_film = film_jitter(sampler, keys)
    if not camera.has_dof:
        return u_film
    return np.concatenate([u_film, sampler.get2d(keys, DIM_LENS)], axis=1)
