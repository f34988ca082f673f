"""The scene camera -> core.Camera, using Blender's own view frame (sensor fit, shift, aspect) so it matches Cycles."""
import numpy as np


def export_camera(b_scene, b_depsgraph, width, height):
    from ...engine_core import Camera

    b_cam_obj = b_scene.camera
    if b_cam_obj is None:
        raise ValueError("The scene has no active camera: set one in Scene Properties")
    b_cam_obj = b_cam_obj.evaluated_get(b_depsgraph)
    b_cam = b_cam_obj.data
    if b_cam.type not in {'PERSP', 'ORTHO'}:
        raise ValueError(f"Camera type {b_cam.type} is not supported yet: use a perspective or orthographic camera")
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
                  clip_start=float(b_cam.clip_start), clip_end=float(b_cam.clip_end), orthographic=ortho)
