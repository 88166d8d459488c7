"""Renders fluid meshes from rankine side by side, same camera and lighting, into one PNG: the
renders of docs/study.md (e.g. the same frame with the refinement off and on).

usage: target/bpy-venv/bin/python pipelines/blender/render_compare.py OUT.png \\
           "LABEL=MESH.ply" ["LABEL=MESH.ply" ...] [--camera X,Y,Z] [--target X,Y,Z] \\
           [--size W,H] [--hemisphere X,Y,Z,R]

Meshes are in rankine's (Blender's) Z-up metres. Workbench engine (no GPU needed), studio
lighting with cavity shading and shadows, the fluid blue on a grey floor; an optional hemisphere
(centre of its flat face and radius, m) stands in for the obstacle. Each panel carries its
LABEL as the render stamp's note.
"""
import os
import sys
import tempfile

import bpy
import numpy as np
from mathutils import Vector


def parse_args(argv):
    out, panels, opt = argv[0], [], {"camera": "1.05,-1.25,1.35", "target": "1.1,0.2,0.0",
                                      "size": "960,540", "hemisphere": None}
    i = 1
    while i < len(argv):
        a = argv[i]
        if a.startswith("--"):
            opt[a[2:]] = argv[i + 1]
            i += 2
            continue
        label, path = a.rsplit("=", 1)
        panels.append((label, path))
        i += 1
    vec = lambda s: [float(c) for c in s.split(",")]
    return out, panels, vec(opt["camera"]), vec(opt["target"]), [int(c) for c in opt["size"].split(",")], \
        vec(opt["hemisphere"]) if opt["hemisphere"] else None


def render(path, label, camera, target, size, hemisphere, png):
    # A clean scene (read_factory_settings would also reset the PLY importer's state).
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "OBJECT"
    scene.display.shading.show_cavity = True
    scene.display.shading.show_shadows = True
    bpy.ops.wm.ply_import(filepath=os.path.abspath(path), forward_axis="Y", up_axis="Z")
    for obj in bpy.context.selected_objects:
        obj.color = (0.25, 0.5, 0.9, 1.0)
    if hemisphere:
        x, y, z, r = hemisphere
        bpy.ops.mesh.primitive_uv_sphere_add(radius=r, location=(x, y, z), segments=48, ring_count=24)
        bpy.context.active_object.color = (0.8, 0.35, 0.25, 1.0)
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(target[0], target[1], -0.001))
    bpy.context.active_object.color = (0.6, 0.6, 0.6, 1.0)
    cam_data = bpy.data.cameras.new("camera")
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = Vector(camera)
    cam.rotation_euler = (Vector(target) - Vector(camera)).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    # The label is burnt in as the render stamp's note, nothing else stamped.
    r = scene.render
    r.use_stamp = True
    for flag in ("date", "time", "render_time", "frame", "frame_range", "memory", "hostname",
                 "camera", "lens", "scene", "marker", "filename", "sequencer_strip"):
        setattr(r, f"use_stamp_{flag}", False)
    r.use_stamp_note = True
    r.stamp_note_text = label
    r.stamp_font_size = 28
    scene.render.filepath = png
    bpy.ops.render.render(write_still=True)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    out, panels, camera, target, size, hemisphere = parse_args(argv)
    images = []
    scratch = tempfile.mkdtemp(prefix="rankine-render-")
    for k, (label, path) in enumerate(panels):
        png = os.path.join(scratch, f"panel{k}.png")
        render(path, label, camera, target, size, hemisphere, png)
        img = bpy.data.images.load(png)
        w, h = img.size
        images.append(np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4))
    strip = np.concatenate(images, axis=1)
    h, w = strip.shape[:2]
    result = bpy.data.images.new("strip", width=w, height=h, alpha=True)
    result.pixels = strip.ravel()
    result.filepath_raw = out
    result.file_format = "PNG"
    result.save()
    print(f"wrote {out} ({w} x {h})")


if __name__ == "__main__":
    main()
