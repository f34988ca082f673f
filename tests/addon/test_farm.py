"""./kajiya farm (issue 15) on the embedded LocalCluster (2 worker processes, loopback): a 3-frame animation of
blend_scenes/cornell_box.blend equals single-machine render()s bit for bit, also after a worker is killed mid-task
and after an interrupted job is resumed; a bad scene fails the job with a message naming the frame."""
import json
import logging
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

import addon_loader
import farm as farm_driver
import farm_blender
from engine_core import farm, render

pytestmark = pytest.mark.usefixtures("warm_kernels")   # the workers load the kernels this process compiled

FRAMES = (1, 2, 3)
SAMPLES, SPLITS = 8, 2


@pytest.fixture(scope="module")
def exported(kajiya, tmp_path_factory):
    """(job dir, manifest, {frame: reference Film}): the animation exported once; each reference an independent
    export of the frame (addon_loader.export_open_scene) rendered by render() on this machine."""
    import bpy
    b_scene, _ = addon_loader.open_scene("cornell_box", engine="KAJIYA")
    b_scene.render.resolution_x, b_scene.render.resolution_y, b_scene.render.resolution_percentage = 20, 16, 100
    cam = b_scene.camera
    for f in FRAMES:                                  # the camera moves: every frame is a different image
        cam.location.x += 0.1 * (f - 1)
        cam.keyframe_insert("location", frame=f)
    b_scene.view_layers[0].use_pass_normal = True
    b_scene.view_layers[0].use_pass_z = True
    b_scene.view_layers[0].kajiya.use_pass_std_error = True
    job = tmp_path_factory.mktemp("farm") / "job"
    manifest = farm_blender.export_frames(b_scene, job, FRAMES, samples=SAMPLES, say=lambda m: None)
    refs = {}
    for f in FRAMES:
        b_scene.frame_set(f)
        scene, camera, _ = addon_loader.export_open_scene()
        info = manifest["frames"][str(f)]
        _, _, settings, _ = farm.load_frame(farm.FrameFile(f, str(job / "scene"), info["geometry"], info["rest"]))
        refs[f], _ = render(scene, camera, settings)
    bpy.ops.wm.read_homefile(use_empty=True)
    return job, manifest, refs


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _fresh(exported, tmp_path):
    job, manifest, refs = exported
    copy = tmp_path / "job"
    shutil.copytree(job, copy)
    return copy, manifest, refs


def _assert_frames_exact(done, refs, out_dir):
    import OpenEXR
    assert sorted(done) == list(FRAMES)
    for f, (film, samples, _) in done.items():
        ref = refs[f]
        assert samples == SAMPLES
        for name in ("sum", "sum_sq", "count", "batch_sum", "batch_count"):
            assert np.array_equal(getattr(film, name), getattr(ref, name)), (f, name)
        assert sorted(film.passes) == sorted(ref.passes) and film.passes
        for name in ref.passes:
            assert np.array_equal(film.passes[name], ref.passes[name]), (f, name)
        with OpenEXR.File(str(out_dir / f"frame_{f:04d}.exr"), separate_channels=True) as exr:
            ch = exr.channels()
            rgb = np.stack([ch[f"ViewLayer.Combined.{c}"].pixels for c in "RGB"], axis=-1)
            se = np.stack([ch[f"ViewLayer.Std Error.{c}"].pixels for c in "RGB"], axis=-1)
        assert np.array_equal(rgb, ref.mean().astype(np.float32))
        assert np.array_equal(se, ref.std_error().astype(np.float32))
        header = _header(out_dir / f"frame_{f:04d}.exr")    # read without bpy: in its process the header is empty
        assert header["Kajiya Samples"] == str(SAMPLES) and "Kajiya Relative Error" in header, sorted(header)
    frames = [refs[f].mean() for f in FRAMES]
    assert not np.array_equal(frames[0], frames[2])            # the animation moves


def _header(path):
    code = "import json, sys, OpenEXR; print(json.dumps({k: v for k, v in OpenEXR.File(sys.argv[1]).header().items()" \
           " if isinstance(v, str)}))"
    return json.loads(subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                                     check=True).stdout)


def test_farm_equals_local_render(exported, client, tmp_path):
    job, manifest, refs = _fresh(exported, tmp_path)
    done = farm_driver.run_job(manifest, job, tmp_path, client, SPLITS)
    _assert_frames_exact(done, refs, tmp_path)
    assert len(list((job / "splits").glob("*.pkl"))) == len(FRAMES) * SPLITS
    # unchanged geometry was written once: the three frames name one geometry blob
    assert len({manifest["frames"][str(f)]["geometry"] for f in FRAMES}) == 1


def _dying_split(frame_file, s0, s1, marker=None):
    """The worker function, but the first call (while ``marker`` exists) kills its own worker process."""
    if marker and os.path.exists(marker):
        os.unlink(marker)
        os.kill(os.getpid(), signal.SIGKILL)
    return farm.render_split(frame_file, s0, s1)


def test_killed_worker_is_retried(exported, client, tmp_path):
    import functools
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])     # the workers cannot import this test module
    job, manifest, refs = _fresh(exported, tmp_path)
    marker = tmp_path / "kill-once"
    marker.write_text("")
    task = functools.partial(_dying_split, marker=str(marker))
    done = farm_driver.run_job(manifest, job, tmp_path, client, SPLITS, task=task)
    assert not marker.exists()                                   # a worker did die
    _assert_frames_exact(done, refs, tmp_path)


def test_interrupted_job_resumes(exported, client, tmp_path):
    job, manifest, refs = _fresh(exported, tmp_path)
    with pytest.raises(KeyboardInterrupt):
        farm_driver.run_job(manifest, job, tmp_path, client, SPLITS, stop_after=3)
    kept = len(list((job / "splits").glob("*.pkl")))
    assert 3 <= kept < len(FRAMES) * SPLITS
    assert not (tmp_path / "frame_0003.exr").exists()           # no partial frame under a final name
    done = farm_driver.run_job(manifest, job, tmp_path, client, SPLITS)
    assert sum(r for _, _, r in done.values()) == len(FRAMES) * SPLITS - kept     # only the missing ones rendered
    _assert_frames_exact(done, refs, tmp_path)


def test_bad_scene_fails_naming_the_frame(exported, client, tmp_path):
    job, manifest, _ = _fresh(exported, tmp_path)
    bad = json.loads(json.dumps(manifest))
    info = bad["frames"]["2"]
    (job / "scene" / f"{'0' * 64}.pkl").write_bytes(b"not a pickle")   # a damaged scene file for frame 2
    info["geometry"] = "0" * 64
    with pytest.raises(farm_driver.FarmError, match=r"frame 2 \(samples"):
        farm_driver.run_job(bad, job, tmp_path, client, SPLITS, retries=1)
    assert not (tmp_path / "frame_0002.exr").exists()


def test_noise_threshold_halts_a_frame(exported, client, tmp_path):
    """A frame whose merged relative error reaches the scene's noise threshold gets no further splits: with a
    threshold every estimate meets, each frame stops after its first split that gives 2 samples a pixel (the first
    point the error is measured), and its image is exactly render() at that many samples; with none, all of them."""
    import dataclasses
    job, manifest, _ = _fresh(exported, tmp_path)
    halting = json.loads(json.dumps(manifest))
    for f in FRAMES:
        halting["frames"][str(f)]["noise_threshold"] = 1e9
    splits = 4                                                   # 2 samples each
    done = farm_driver.run_job(halting, job, tmp_path / "halted", client, splits)
    for f in FRAMES:
        film, samples, _ = done[f]
        assert samples == SAMPLES // splits, (f, samples)
        info = manifest["frames"][str(f)]
        scene, camera, settings, _ = farm.load_frame(farm.FrameFile(f, str(job / "scene"), info["geometry"],
                                                                    info["rest"]))
        ref, _ = render(scene, camera, dataclasses.replace(settings, samples=samples))
        assert np.array_equal(film.mean(), ref.mean()) and np.array_equal(film.count, ref.count)
    full = farm_driver.run_job(manifest, job, tmp_path / "full", client, splits)
    assert all(samples == SAMPLES for _, samples, _ in full.values())       # the control: no threshold, no halt


def test_export_says_what_the_farm_does_not_honour(kajiya, tmp_path):
    """A time limit and adaptive sampling do not apply on the farm: the export says so once a job, not silently."""
    b_scene, _ = addon_loader.open_scene("cornell_box", engine="KAJIYA")
    b_scene.render.resolution_x, b_scene.render.resolution_y, b_scene.render.resolution_percentage = 8, 8, 100
    said = []
    farm_blender.export_frames(b_scene, tmp_path / "plain", (1, 2), samples=2, say=said.append)
    assert not [m for m in said if "farm" in m], said                # the defaults: nothing to say
    b_scene.kajiya.time_limit, b_scene.kajiya.use_adaptive_sampling = 30.0, True
    said = []
    manifest = farm_blender.export_frames(b_scene, tmp_path / "limited", (1, 2), samples=2, say=said.append)
    notes = [m for m in said if "on the farm" in m or "farm splits" in m]
    assert len(notes) == 2, said                                      # once a job, not once a frame
    assert "time limit (30 s) does not apply on the farm" in notes[0] and "adaptive sampling" in notes[1], notes
    assert all(info["samples"] == 2 for info in manifest["frames"].values())
