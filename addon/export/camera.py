"""The scene camera -> core.Camera, using Blender's own view frame (sensor fit, shift, aspect) so it matches Cycles,
its panoramic projections and its depth of field as Cycles reads them (intern/cycles/blender/camera.cpp)."""
import numpy as np


def export_camera(b_scene, b_depsgraph, width, height):
    from ...engine_core import Camera

    b_cam_obj = b_scene.camera
    if b_cam_obj is None:
        raise ValueError("The scene has no active camera: set one in Scene Properties")
    b_cam_obj = b_cam_obj.evaluated_get(b_depsgraph)
    b_cam = b_cam_obj.data
    if b_cam.type not in {'PERSP', 'ORTHO', 'PANO'}:
        raise ValueError(f"Camera type {b_cam.type} is not supported yet: use a perspective, orthographic or "
                         "panoramic camera")
    if b_cam.type == 'PANO':
        m = _rigid(b_cam_obj)
        return Camera(world_from_camera=m, width=int(width), height=int(height), clip_start=float(b_cam.clip_start),
                      clip_end=float(b_cam.clip_end), **_panorama(b_scene, b_cam, width, height),
                      **_depth_of_field(b_cam, m, False, b_depsgraph))
    ortho = b_cam.type == 'ORTHO'
    # view_frame() gives the image-plane corners in camera space with sensor fit, shift and render aspect applied;
    # for an orthographic camera their x, y are the view's extent in meters.
    corners = np.array([tuple(v) for v in b_cam.view_frame(scene=b_scene)], np.float64)   # (4, 3), z < 0
    if not ortho:
        corners = corners / -corners[:, 2:3]                                               # project to z = -1
    x_min, x_max = corners[:, 0].min(), corners[:, 0].max()
    y_min, y_max = corners[:, 1].min(), corners[:, 1].max()
    m = np.array(b_cam_obj.matrix_world, np.float64)
    # Remove scale so directions stay rigidly transformed.
    m[:3, :3] = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
    return Camera(world_from_camera=m, frame=(x_min, x_max, y_min, y_max), width=int(width), height=int(height),
                  clip_start=float(b_cam.clip_start), clip_end=float(b_cam.clip_end), orthographic=ortho,
                  **_depth_of_field(b_cam, m, ortho, b_depsgraph))


def _rigid(b_cam_obj):
    """The camera's world matrix with its scale removed (directions stay rigidly transformed)."""
    m = np.array(b_cam_obj.matrix_world, np.float64)
    m[:3, :3] = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
    return m


def _panorama(b_scene, b_cam, width, height):
    """Camera keyword arguments of a panoramic camera, read as Cycles reads them (blender/camera.cpp).

    The settings live on the camera data (``Camera.panorama_type``, ``latitude_min``, ...) in every Blender from
    4.2 (older files kept them in ``camera.cycles``, read as a fallback). The image spans the projection's unit
    square offset by the camera shift (Cycles' panorama viewplane). The equisolid and polynomial fisheyes see a
    sensor fitted to the render's aspect (pixel aspect included) by the camera's Sensor Fit; Central Cylindrical's
    height range is divided by its radius. Panorama types Kajiya does not know (a newer Blender's) are an error, not
    a silent other projection.
    """
    from ...engine_core import PANORAMAS
    b_source = b_cam if hasattr(b_cam, "panorama_type") else getattr(b_cam, "cycles", b_cam)
    kind = str(getattr(b_source, "panorama_type", "FISHEYE_EQUISOLID"))
    if kind not in PANORAMAS:
        raise ValueError(f"Panorama type {kind} is not supported: use Equirectangular, a fisheye, Mirror Ball, "
                         "Equiangular Cubemap Face or Central Cylindrical")
    render = b_scene.render
    x_ratio = float(width) * float(render.pixel_aspect_x)
    y_ratio = float(height) * float(render.pixel_aspect_y)
    fit = b_cam.sensor_fit
    horizontal = x_ratio > y_ratio if fit == 'AUTO' else fit == 'HORIZONTAL'
    size = float(b_cam.sensor_height if fit == 'VERTICAL' else b_cam.sensor_width)
    sensor = (size, size * y_ratio / x_ratio) if horizontal else (size * x_ratio / y_ratio, size)
    sx, sy = float(b_cam.shift_x), float(b_cam.shift_y)
    out = {"panorama": kind, "frame": (sx, 1.0 + sx, sy, 1.0 + sy), "sensor": sensor,
           "latitude_range": (float(b_source.latitude_min), float(b_source.latitude_max)),
           "longitude_range": (float(b_source.longitude_min), float(b_source.longitude_max)),
           "fisheye_fov": float(b_source.fisheye_fov), "fisheye_lens": float(b_source.fisheye_lens)}
    if hasattr(b_source, "fisheye_polynomial_k0"):
        out["fisheye_polynomial"] = tuple(float(getattr(b_source, f"fisheye_polynomial_k{i}")) for i in range(5))
    if kind == "CENTRAL_CYLINDRICAL":
        radius = max(float(b_cam.central_cylindrical_radius), 1e-6)
        out["cylindrical_range"] = (float(b_cam.central_cylindrical_range_u_min),
                                    float(b_cam.central_cylindrical_range_u_max),
                                    float(b_cam.central_cylindrical_range_v_min) / radius,
                                    float(b_cam.central_cylindrical_range_v_max) / radius)
    return out


def _depth_of_field(b_cam, m, ortho, b_depsgraph):
    """Camera keyword arguments of the thin lens; none (a pinhole) when Depth of Field is off.

    Cycles' aperture radius: lens (mm) * 1e-3 / (2 f-stop) m, or 1 / (2 f-stop) m for an orthographic camera (the
    f-stop is clamped to at least 1e-5); blades, rotation and ratio are passed through. The scene's unit scale plays
    no part (measured: Cycles' render with unit scale 0.01 is the same bit for bit).
    """
    dof = b_cam.dof
    if not dof.use_dof:
        return {}
    fstop = max(float(dof.aperture_fstop), 1e-5)
    radius = 1.0 / (2.0 * fstop) if ortho else float(b_cam.lens) * 1e-3 / (2.0 * fstop)
    return {"aperture_radius": radius, "focus_distance": _focus_distance(dof, m, b_depsgraph),
            "aperture_blades": int(dof.aperture_blades), "aperture_rotation": float(dof.aperture_rotation),
            "aperture_ratio": max(float(dof.aperture_ratio), 1e-6)}


def _focus_distance(dof, m, b_depsgraph):
    """Focus distance in m: the setting, or, with a Focus Object, Cycles' |view axis . (camera - target)|, the
    depth of the object's origin (of its Focus Bone's head, for an armature) along the view axis."""
    b_target = dof.focus_object
    if b_target is None:
        return float(dof.focus_distance)
    b_target = b_target.evaluated_get(b_depsgraph)
    target = np.array(b_target.matrix_world, np.float64)
    pose = getattr(b_target, "pose", None)
    b_bone = pose.bones.get(dof.focus_subtarget) if pose is not None and dof.focus_subtarget else None
    if b_bone is not None:
        target = target @ np.array(b_bone.matrix, np.float64)
    view_axis = m[:3, 2]                                   # unit (scale removed); the camera looks down -z
    return float(abs(np.dot(view_axis, m[:3, 3] - target[:3, 3])))
