"""Run by Blender (blender -b --factory-startup --python tests/clients/blender_bvh.py
-- IN.bvh OUT.json SCALE FRAMES [EXPORT.bvh]): import IN.bvh with Blender's own
BVH importer (io_anim_bvh, its defaults: y up in the file, -z forward), then
write OUT.json with each pose bone's head in world space (metres: the file's
units times SCALE) for frames 1..FRAMES, and, when EXPORT.bvh is given,
write the armature back out with Blender's own BVH exporter (centimetres).

{"bones": [names], "frames": [{bone: [x, y, z]}, ...], "fps": N} in Blender's
coordinates (z up): a point (x, y, z) of the file is (x, -z, y) here."""
import builtins
import json
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
src, out, scale, frames = argv[0], argv[1], float(argv[2]), int(argv[3])
export = argv[4] if len(argv) > 4 else None

bpy.ops.wm.read_factory_settings(use_empty=True)

# Debian 12's Blender 3.4.1 runs on Python 3.11, which dropped open()'s "U"
# mode; its BVH importer still opens files with 'rU' (upstream changed it to
# 'r' later).  The importer is used unchanged, with an open() that drops "U".
import io_anim_bvh.import_bvh as import_bvh  # noqa: E402

import_bvh.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)

res = bpy.ops.import_anim.bvh(filepath=src, global_scale=scale, frame_start=1,
                              use_fps_scale=False, update_scene_fps=True,
                              update_scene_duration=True, rotate_mode="NATIVE")
assert res == {"FINISHED"}, res
ob = bpy.context.object
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 1, frames
result = {"bones": [b.name for b in ob.pose.bones], "fps": scene.render.fps, "frames": []}
for f in range(1, frames + 1):
    scene.frame_set(f)
    result["frames"].append({pb.name: list(ob.matrix_world @ pb.head) for pb in ob.pose.bones})
if export:
    res = bpy.ops.export_anim.bvh(filepath=export, global_scale=100, frame_start=1,
                                  frame_end=frames, rotate_mode="NATIVE")
    assert res == {"FINISHED"}, res
with open(out, "w") as f:
    json.dump(result, f)
