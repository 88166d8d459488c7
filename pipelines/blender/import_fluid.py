"""Import a rankine surface mesh sequence into Blender as one animated object.

The surface stage of rankine writes one mesh per frame, ``fluid_NNNN.ply``
(binary little endian, see ``comment rankine ...`` header lines) or
``fluid_NNNN.obj``, into one folder.  Topology changes every frame, so the
sequence cannot be a shape-key animation.  This module turns such a folder
into a single animated object:

* Blender 4.5+/5.x: one object whose Geometry Nodes modifier loads the file
  for the current scene frame with the "Import PLY"/"Import OBJ" node.  The
  file path is computed from the scene frame inside the node tree, so the
  animation survives save and reopen with no Python handler.
* Older Blender (no import nodes): one object per frame, parented to an
  empty, with constant ``hide_viewport``/``hide_render`` keyframes so that
  exactly one of them is visible on each frame.

Vertex attributes: rankine's PLY meshes carry ``velocity_x``, ``velocity_y``,
``velocity_z`` and ``speed`` (m/s) and ``vorticity`` (1/s) per vertex, which
Blender's PLY import keeps as float point attributes.  When they are present
the three components are combined into one vector point attribute named
``velocity`` (m/s: one Blender unit is one metre, and Cycles reads the
attribute per second, so no scaling), scene motion blur is switched on
(``--no-motion-blur`` leaves it off), and the water material turns whiter
where the vorticity is high (an Attribute node reading ``vorticity`` through
a Map Range whose "From Max", 40 1/s by default, sets where it is fully white).

Solids: ``rankine mesh`` copies the cache's solid meshes into ``MESH_DIR/solids/``
(``NN_NAME.obj`` in their rest placement, NN the scene's ``[[boundary]]`` index)
with ``poses.csv`` (the cache's ``solids.csv``: per frame and moving solid the
translation t and unit quaternion q with x_world = R(q) x_rest + t).  Each
becomes an object in a "solids" collection with a neutral material; moving
ones get location and quaternion keyframes at every frame (linear
interpolation, quaternion signs kept continuous so nothing flips).  The fluid
goes into a "fluid" collection.

The world of rankine is Z-up like Blender, so no axis conversion is applied.
A frame missing inside the range shows the previous file; frames before the
first or after the last file show the first or last file.

Headless use::

    blender -b --python pipelines/blender/import_fluid.py -- \\
        MESH_DIR OUT.blend [--fps F] [--material | --no-material] [--relative]
        [--motion-blur | --no-motion-blur] [--alembic OUT.abc]
        [--preview DIR [--preview-size WxH] [--preview-every N]]

``--alembic OUT.abc`` also exports the fluid and the solids over the frame range
as one Alembic archive (the evaluated fluid mesh of every frame with its
``velocity`` as Alembic ``.velocities``, the solids with their animated
transforms) for Houdini, Maya and render farms.

``--preview DIR`` renders a flipbook with Workbench (no GPU needed; studio
light, cavity and shadows, the frame number stamped), ``DIR/frame_NNNN.png``
for every N-th frame of the range (``--preview-every``, default 1) at
``--preview-size`` (default 320x180), through a camera placed automatically
to frame the fluid and the solids over the shot, plus ``DIR/contact_sheet.png``:
6 frames evenly spread over the range, 3 x 2.  Saved .blend files keep the
import's own camera-free scene: the preview camera is removed again.

As a module (``bpy`` wheel or inside Blender)::

    import import_fluid
    obj = import_fluid.import_sequence("/path/to/meshes", "/tmp/out.blend")
"""

import argparse
import math
import os
import re
import sys
from dataclasses import dataclass, field

import bpy
import mathutils

FILE_PATTERN = re.compile(r"^fluid_(\d+)\.(ply|obj)$")
DEFAULT_FPS = 24.0
OBJECT_NAME = "fluid"
NODE_GROUP_NAME = "rankine_fluid_sequence"
FOLDER_NODE_NAME = "Mesh folder"
MATERIAL_NAME = "rankine_water"
VELOCITY_COMPONENTS = ("velocity_x", "velocity_y", "velocity_z")
VELOCITY_ATTRIBUTE = "velocity"
VORTICITY_ATTRIBUTE = "vorticity"
FOAM_NODE_NAME = "Vorticity to foam"
FOAM_FULL_VORTICITY = 40.0
SOLIDS_FOLDER = "solids"
POSES_FILE = "poses.csv"
SOLID_FILE_PATTERN = re.compile(r"^(\d+)_([A-Za-z0-9_-]+)\.obj$")
SOLID_MATERIAL_NAME = "rankine_solid"
FLUID_COLLECTION = "fluid"
SOLIDS_COLLECTION = "solids"
METHODS = ("auto", "geometry_nodes", "objects")

_PLY_SCALAR_SIZES = {
    "char": 1, "int8": 1, "uchar": 1, "uint8": 1,
    "short": 2, "int16": 2, "ushort": 2, "uint16": 2,
    "int": 4, "int32": 4, "uint": 4, "uint32": 4,
    "float": 4, "float32": 4, "double": 8, "float64": 8,
}
_MAX_HEADER_BYTES = 64 * 1024
_FPS_COMMENT = re.compile(r"rankine\s+fps\s+([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)")


class FluidImportError(RuntimeError):
    """Raised when a mesh sequence folder cannot be turned into an animation."""


@dataclass
class MeshSequence:
    """The files of one mesh sequence, found in ``directory``.

    ``frames`` maps each frame number to its file's absolute path;
    ``digits`` is the zero-padded width of the frame number in the names
    (as Rust's ``{:0digits}`` would write it); ``extension`` is ``ply`` or
    ``obj``; ``vertex_counts`` holds the vertex count of each PLY header;
    ``fps`` is the rate found in the ``rankine fps`` header comment, if any;
    ``attributes`` holds the vertex property names of the first PLY file.
    """

    directory: str
    extension: str
    digits: int
    frames: dict
    vertex_counts: dict = field(default_factory=dict)
    fps: float = None
    attributes: tuple = ()
    prefix: str = "fluid_"

    @property
    def has_velocity(self):
        """Whether the meshes carry the velocity components."""
        return all(name in self.attributes for name in VELOCITY_COMPONENTS)

    @property
    def has_vorticity(self):
        """Whether the meshes carry the vorticity magnitude."""
        return VORTICITY_ATTRIBUTE in self.attributes

    @property
    def first(self):
        """First frame number of the sequence."""
        return min(self.frames)

    @property
    def last(self):
        """Last frame number of the sequence."""
        return max(self.frames)

    def gaps(self):
        """Return the runs ``(start, end)`` of frames with no file, inclusive."""
        runs = []
        numbers = sorted(self.frames)
        for before, after in zip(numbers, numbers[1:]):
            if after - before > 1:
                runs.append((before + 1, after - 1))
        return runs


def read_ply_header(path):
    """Parse the header of a PLY file and check that its body is large enough.

    Returns a dict with ``format``, ``comments`` (list of str), ``vertices``
    and ``faces`` (element counts) and ``vertex_properties`` (names).  Raises :class:`FluidImportError` naming
    the file when it is not a readable PLY mesh.
    """
    try:
        with open(path, "rb") as handle:
            head = handle.read(_MAX_HEADER_BYTES)
        size = os.path.getsize(path)
    except OSError as err:
        raise FluidImportError(f"cannot read mesh file {path}: {err.strerror}") from err
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise FluidImportError(f"cannot read mesh file {path}: not a PLY file (no 'ply' ... 'end_header' header)")
    newline = head.find(b"\n", end)
    body_start = newline + 1 if newline >= 0 else len(head)
    lines = head[:end].decode("ascii", errors="replace").splitlines()

    info = {"format": None, "comments": [], "vertices": None, "faces": 0, "vertex_properties": ()}
    elements = []
    for line in lines[1:]:
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) >= 2:
            info["format"] = words[1]
        elif words[0] == "comment":
            info["comments"].append(line.partition("comment")[2].strip())
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append({"name": words[1], "count": int(words[2]), "properties": []})
        elif words[0] == "property" and elements:
            elements[-1]["properties"].append(words[1:])
    if info["format"] not in ("binary_little_endian", "binary_big_endian", "ascii"):
        raise FluidImportError(f"cannot read mesh file {path}: unknown PLY format {info['format']!r}")

    minimum_body = 0
    for element in elements:
        if element["name"] == "vertex":
            info["vertices"] = element["count"]
            info["vertex_properties"] = tuple(prop[-1] for prop in element["properties"])
        elif element["name"] == "face":
            info["faces"] = element["count"]
        record = 0
        for prop in element["properties"]:
            if prop[0] == "list" and len(prop) >= 3:
                count_size = _PLY_SCALAR_SIZES.get(prop[1], 1)
                index_size = _PLY_SCALAR_SIZES.get(prop[2], 4)
                record += count_size + 3 * index_size
            else:
                record += _PLY_SCALAR_SIZES.get(prop[0], 0)
        minimum_body += record * element["count"]
    if info["vertices"] is None:
        raise FluidImportError(f"cannot read mesh file {path}: PLY header has no 'element vertex'")
    if info["format"] != "ascii" and size - body_start < minimum_body:
        raise FluidImportError(
            f"cannot read mesh file {path}: file is truncated "
            f"({size - body_start} data bytes, header needs at least {minimum_body})"
        )
    return info


def _fps_from_comments(comments):
    """Return the rate of the first ``rankine fps F`` comment, or None."""
    for comment in comments:
        match = _FPS_COMMENT.search(comment)
        if match:
            return float(match.group(1))
    return None


def _obj_comments(path):
    """Check that an OBJ file is readable and return its leading ``#`` comments."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(_MAX_HEADER_BYTES)
    except OSError as err:
        raise FluidImportError(f"cannot read mesh file {path}: {err.strerror}") from err
    comments = []
    for line in head.decode("utf-8", errors="replace").splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            break
        comments.append(stripped.lstrip("#").strip())
    return comments


def scan_sequence(mesh_dir):
    """Find and check the ``fluid_NNNN.ply``/``.obj`` files of ``mesh_dir``.

    PLY files are used when both kinds are present.  Every file's header is
    read (only the header), so a bad file is reported before Blender is
    touched.  Raises :class:`FluidImportError` naming the folder or file.
    """
    directory = os.path.abspath(os.path.expanduser(str(mesh_dir)))
    if not os.path.exists(directory):
        raise FluidImportError(f"mesh folder does not exist: {directory}")
    if not os.path.isdir(directory):
        raise FluidImportError(f"mesh folder is not a folder: {directory}")

    found = {"ply": {}, "obj": {}}
    for name in os.listdir(directory):
        match = FILE_PATTERN.match(name)
        if not match:
            continue
        digits, extension = match.groups()
        frame = int(digits)
        if frame in found[extension]:
            other = os.path.basename(found[extension][frame][0])
            raise FluidImportError(f"frame {frame} has two files in {directory}: {other} and {name}")
        found[extension][frame] = (os.path.join(directory, name), digits)
    extension = "ply" if found["ply"] else "obj"
    files = found[extension]
    if not files:
        raise FluidImportError(f"no fluid_NNNN.ply or fluid_NNNN.obj files in mesh folder {directory}")

    width = min(len(digits) for _, digits in files.values())
    for frame, (path, digits) in files.items():
        if digits != f"{frame:0{width}d}":
            raise FluidImportError(
                f"inconsistent frame number padding in {directory}: {os.path.basename(path)} "
                f"(expected fluid_{frame:0{width}d}.{extension})"
            )

    sequence = MeshSequence(directory, extension, width, {f: p for f, (p, _) in files.items()})
    for frame in sorted(sequence.frames):
        path = sequence.frames[frame]
        if extension == "ply":
            header = read_ply_header(path)
            sequence.vertex_counts[frame] = header["vertices"]
            comments = header["comments"]
            if frame == sequence.first:
                sequence.attributes = header["vertex_properties"]
        else:
            comments = _obj_comments(path)
        if sequence.fps is None:
            sequence.fps = _fps_from_comments(comments)
    return sequence


def set_scene_timing(scene, first, last, fps):
    """Set the frame range and the frame rate; fractional rates use ``fps_base``."""
    if fps <= 0:
        raise FluidImportError(f"frame rate must be positive, got {fps}")
    scene.frame_start = first
    scene.frame_end = last
    scene.frame_current = first
    whole = max(1, round(fps))
    scene.render.fps = whole
    scene.render.fps_base = whole / fps


def make_water_material(name=MATERIAL_NAME, foam=False):
    """Create a clear, slightly blue water material (Principled BSDF).

    With ``foam`` the surface is mixed towards a white diffuse shader by the
    mesh's ``vorticity`` attribute (0 at rest, fully white at
    ``FOAM_FULL_VORTICITY`` 1/s; the Map Range node named ``FOAM_NODE_NAME``).
    """
    material = bpy.data.materials.new(name)
    if material.node_tree is None:
        material.use_nodes = True
    bsdf = next(node for node in material.node_tree.nodes if node.type == "BSDF_PRINCIPLED")
    settings = {
        "Base Color": (0.8, 0.93, 1.0, 1.0),
        "Roughness": 0.05,
        "IOR": 1.33,
        "Transmission Weight": 1.0,
        "Transmission": 1.0,
    }
    for socket_name, value in settings.items():
        socket = bsdf.inputs.get(socket_name)
        if socket is not None:
            socket.default_value = value
    material.diffuse_color = (0.3, 0.55, 0.95, 1.0)
    if foam:
        _add_foam(material, bsdf)
    return material


def _add_foam(material, water):
    """Mix ``water`` towards white where the ``vorticity`` attribute is high."""
    nodes, links = material.node_tree.nodes, material.node_tree.links
    output = next(node for node in nodes if node.type == "OUTPUT_MATERIAL")
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_type = "GEOMETRY"
    attribute.attribute_name = VORTICITY_ATTRIBUTE
    to_foam = nodes.new("ShaderNodeMapRange")
    to_foam.name = FOAM_NODE_NAME
    to_foam.label = "Vorticity (1/s) to foam"
    to_foam.inputs["From Min"].default_value = 0.0
    to_foam.inputs["From Max"].default_value = FOAM_FULL_VORTICITY
    to_foam.clamp = True
    foam = nodes.new("ShaderNodeBsdfPrincipled")
    foam.label = "Foam"
    foam.inputs["Base Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    foam.inputs["Roughness"].default_value = 0.6
    mix = nodes.new("ShaderNodeMixShader")
    links.new(attribute.outputs["Fac"], to_foam.inputs["Value"])
    links.new(to_foam.outputs["Result"], mix.inputs["Fac"])
    links.new(water.outputs["BSDF"], mix.inputs[1])
    links.new(foam.outputs["BSDF"], mix.inputs[2])
    links.new(mix.outputs["Shader"], output.inputs["Surface"])


def scene_collection(scene, name):
    """The collection ``name`` under the scene's master collection, created when missing."""
    collection = bpy.data.collections.get(name)
    if collection is None:
        collection = bpy.data.collections.new(name)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    return collection


def read_poses(path):
    """Poses of ``poses.csv``: {solid index: [(frame, (tx, ty, tz), (qw, qx, qy, qz)), ...]}
    in frame order, with each quaternion's sign chosen nearest to the one before (q and -q are
    the same rotation; keyframes of opposite signs would spin the object the long way)."""
    poses = {}
    try:
        with open(path, encoding="ascii") as handle:
            lines = handle.read().splitlines()
    except OSError as err:
        raise FluidImportError(f"cannot read solid poses {path}: {err.strerror}") from err
    if not lines or lines[0] != "frame,time,solid,tx,ty,tz,qx,qy,qz,qw":
        raise FluidImportError(f"cannot read solid poses {path}: not a rankine solids.csv (header {lines[:1]})")
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split(",")
        try:
            frame, solid = int(fields[0]), int(fields[2])
            tx, ty, tz, qx, qy, qz, qw = (float(v) for v in fields[3:10])
        except (ValueError, IndexError) as err:
            raise FluidImportError(f"cannot read solid poses {path}: line {number}: {err}") from err
        poses.setdefault(solid, []).append((frame, (tx, ty, tz), (qw, qx, qy, qz)))
    for solid, rows in poses.items():
        rows.sort(key=lambda row: row[0])
        for k in range(1, len(rows)):
            frame, t, q = rows[k]
            if sum(a * b for a, b in zip(rows[k - 1][2], q)) < 0.0:
                rows[k] = (frame, t, tuple(-c for c in q))
    return poses


def make_solid_material(name=SOLID_MATERIAL_NAME):
    """A neutral grey, slightly rough material for the solids."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if material.node_tree is None:
        material.use_nodes = True
    bsdf = next(node for node in material.node_tree.nodes if node.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (0.55, 0.55, 0.55, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.5
    material.diffuse_color = (0.55, 0.55, 0.55, 1.0)
    return material


def import_solids(mesh_dir, scene, material=True):
    """Import ``MESH_DIR/solids/NN_NAME.obj`` as objects in the "solids" collection, keyed from
    ``poses.csv``; returns {solid index: object} (empty when the folder has no solids). The
    object is named NAME (Blender numbers repeats, "box.001") and carries the index as the
    custom property ``rankine_solid``."""
    folder = os.path.join(mesh_dir, SOLIDS_FOLDER)
    if not os.path.isdir(folder):
        return {}
    files = sorted(name for name in os.listdir(folder) if SOLID_FILE_PATTERN.match(name))
    if not files:
        return {}
    poses_path = os.path.join(folder, POSES_FILE)
    poses = read_poses(poses_path) if os.path.exists(poses_path) else {}
    collection = scene_collection(scene, SOLIDS_COLLECTION)
    grey = make_solid_material() if material else None
    solids = {}
    for name in files:
        index, label = SOLID_FILE_PATTERN.match(name).groups()
        index = int(index)
        created = _import_file_as_objects(os.path.join(folder, name), "obj")
        if len(created) != 1:
            raise FluidImportError(f"solid mesh {os.path.join(folder, name)} gave {len(created)} objects, not one")
        obj = created[0]
        for other in list(obj.users_collection):
            other.objects.unlink(obj)
        collection.objects.link(obj)
        obj.name = label
        obj.data.name = label
        obj["rankine_solid"] = index
        if grey is not None:
            obj.data.materials.clear()
            obj.data.materials.append(grey)
        obj.location = (0.0, 0.0, 0.0)
        obj.rotation_mode = "QUATERNION"
        obj.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
        obj.scale = (1.0, 1.0, 1.0)
        for frame, t, q in poses.get(index, []):
            obj.location = t
            obj.rotation_quaternion = q
            obj.keyframe_insert("location", frame=frame)
            obj.keyframe_insert("rotation_quaternion", frame=frame)
        for curve in object_fcurves(obj):
            for point in curve.keyframe_points:
                point.interpolation = "LINEAR"
        solids[index] = obj
    return solids


def geometry_nodes_supported(extension):
    """Return True when this Blender has the import node for ``extension``."""
    return hasattr(bpy.types, f"GeometryNodeImport{extension.upper()}")


def format_string_supported():
    """Return True when this Blender has the Format String node (5.0+)."""
    return hasattr(bpy.types, "FunctionNodeFormatString")


class _TreeBuilder:
    """Small helper that adds nodes to a tree in columns, left to right."""

    def __init__(self, tree):
        self.tree = tree
        self.column = 0

    def add(self, node_type, row=0, **properties):
        """Add a node in the current column and set its RNA properties."""
        node = self.tree.nodes.new(node_type)
        for key, value in properties.items():
            setattr(node, key, value)
        node.location = (self.column * 220.0, -row * 180.0)
        return node

    def next_column(self):
        """Move on to the next column."""
        self.column += 1

    def link(self, output, socket):
        """Link an output socket to an input socket."""
        self.tree.links.new(output, socket)


def _build_file_frame(builder, sequence, frame_socket):
    """Add nodes mapping the scene frame to the frame number of the file shown.

    The frame is floored (sub-frames show the frame before), clamped to the
    sequence, and every run of missing frames is mapped to the frame before it.
    Returns the float socket carrying the file's frame number.
    """
    builder.next_column()
    floor = builder.add("ShaderNodeMath", operation="FLOOR", label="Whole frame")
    builder.link(frame_socket, floor.inputs[0])
    builder.next_column()
    clamp = builder.add("ShaderNodeClamp", label="Clamp to sequence")
    clamp.inputs["Min"].default_value = sequence.first
    clamp.inputs["Max"].default_value = sequence.last
    builder.link(floor.outputs[0], clamp.inputs["Value"])
    current = clamp.outputs["Result"]
    for start, end in sequence.gaps():
        builder.next_column()
        inside = builder.add("FunctionNodeCompare", data_type="FLOAT", operation="EQUAL",
                             label=f"Missing {start}-{end}")
        inside.inputs["B"].default_value = (start + end) / 2.0
        inside.inputs["Epsilon"].default_value = (end - start) / 2.0 + 0.25
        builder.link(current, inside.inputs["A"])
        hold = builder.add("GeometryNodeSwitch", row=1, input_type="FLOAT", label=f"Hold {start - 1}")
        hold.inputs["True"].default_value = start - 1
        builder.link(inside.outputs["Result"], hold.inputs["Switch"])
        builder.link(current, hold.inputs["False"])
        current = hold.outputs["Output"]
    return current


def _add_folder_node(builder, sequence, row):
    """Add the String node holding the mesh folder (see :func:`set_mesh_folder`)."""
    folder = builder.add("FunctionNodeInputString", row=row, label="Mesh folder")
    folder.name = FOLDER_NODE_NAME
    folder.string = os.path.join(sequence.directory, "")
    return folder.outputs["String"]


def set_mesh_folder(obj, folder):
    """Point the Geometry Nodes object ``obj`` at another mesh folder.

    ``folder`` may be absolute or ``//``-relative to the .blend file.
    """
    tree = obj.modifiers[0].node_group
    tree.nodes[FOLDER_NODE_NAME].string = os.path.join(folder, "")


def _build_path_with_format_string(builder, sequence, file_frame):
    """Build the file path with one Format String node (Blender 5.0+)."""
    folder = _add_folder_node(builder, sequence, row=1)
    builder.next_column()
    node = builder.add("FunctionNodeFormatString", label="File path")
    node.format_items.new("STRING", "folder")
    node.format_items.new("INT", "frame")
    node.inputs["Format"].default_value = f"{{folder}}{sequence.prefix}{{frame:0{sequence.digits}}}.{sequence.extension}"
    builder.link(folder, node.inputs["folder"])
    builder.link(file_frame, node.inputs["frame"])
    return node.outputs["String"]


def _build_path_with_join_strings(builder, sequence, file_frame):
    """Build the file path with Value to String, Slice String and Join Strings.

    Zero padding: ``frame + 10**digits`` is printed and its leading ``1`` is
    sliced off; frames with more digits than the padding are printed as they are.
    """
    limit = 10 ** sequence.digits
    builder.next_column()
    shifted = builder.add("ShaderNodeMath", operation="ADD", label="Frame + 10^digits")
    shifted.inputs[1].default_value = limit
    builder.link(file_frame, shifted.inputs[0])
    is_wide = builder.add("FunctionNodeCompare", row=1, data_type="FLOAT", operation="GREATER_EQUAL",
                          label="Wider than padding")
    is_wide.inputs["B"].default_value = limit
    builder.link(file_frame, is_wide.inputs["A"])

    builder.next_column()
    shifted_text = builder.add("FunctionNodeValueToString")
    shifted_text.inputs["Decimals"].default_value = 0
    builder.link(shifted.outputs[0], shifted_text.inputs["Value"])
    plain_text = builder.add("FunctionNodeValueToString", row=1)
    plain_text.inputs["Decimals"].default_value = 0
    builder.link(file_frame, plain_text.inputs["Value"])

    builder.next_column()
    padded = builder.add("FunctionNodeSliceString", label="Zero padded")
    padded.inputs["Position"].default_value = 1
    padded.inputs["Length"].default_value = sequence.digits
    builder.link(shifted_text.outputs["String"], padded.inputs["String"])

    builder.next_column()
    number = builder.add("GeometryNodeSwitch", input_type="STRING", label="Frame text")
    builder.link(is_wide.outputs["Result"], number.inputs["Switch"])
    builder.link(padded.outputs["String"], number.inputs["False"])
    builder.link(plain_text.outputs["String"], number.inputs["True"])
    folder = _add_folder_node(builder, sequence, row=1)
    prefix = builder.add("FunctionNodeInputString", row=2, label="Name prefix")
    prefix.string = sequence.prefix
    suffix = builder.add("FunctionNodeInputString", row=3, label="Extension")
    suffix.string = "." + sequence.extension

    builder.next_column()
    join = builder.add("GeometryNodeStringJoin", label="File path")
    # A new link to a multi-input socket goes in front of the earlier ones,
    # so the parts are linked last to first.
    for part in (suffix.outputs["String"], number.outputs["Output"], prefix.outputs["String"], folder):
        builder.link(part, join.inputs["Strings"])
    return join.outputs["String"]


def _build_frame_path(builder, sequence):
    """Add the nodes computing the path of the sequence's file for the scene frame."""
    time = builder.add("GeometryNodeInputSceneTime")
    file_frame = _build_file_frame(builder, sequence, time.outputs["Frame"])
    if format_string_supported():
        return _build_path_with_format_string(builder, sequence, file_frame)
    return _build_path_with_join_strings(builder, sequence, file_frame)


def _build_velocity(builder, geometry, names=VELOCITY_COMPONENTS):
    """Store the ``velocity`` vector point attribute from the three PLY components ``names``."""
    builder.next_column()
    components = []
    for row, name in enumerate(names):
        node = builder.add("GeometryNodeInputNamedAttribute", row=row, data_type="FLOAT", label=name)
        node.inputs["Name"].default_value = name
        components.append(node.outputs["Attribute"])
    builder.next_column()
    combine = builder.add("ShaderNodeCombineXYZ", label="Velocity (m/s)")
    for socket, value in zip(("X", "Y", "Z"), components):
        builder.link(value, combine.inputs[socket])
    builder.next_column()
    store = builder.add("GeometryNodeStoreNamedAttribute", data_type="FLOAT_VECTOR", domain="POINT",
                        label="velocity for motion blur")
    store.inputs["Name"].default_value = VELOCITY_ATTRIBUTE
    builder.link(geometry, store.inputs["Geometry"])
    builder.link(combine.outputs["Vector"], store.inputs["Value"])
    return store.outputs["Geometry"]


def build_node_group(sequence, material):
    """Build the Geometry Nodes group that loads the file of the current frame."""
    tree = bpy.data.node_groups.new(NODE_GROUP_NAME, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    builder = _TreeBuilder(tree)

    path = _build_frame_path(builder, sequence)

    builder.next_column()
    loader = builder.add(f"GeometryNodeImport{sequence.extension.upper()}")
    builder.link(path, loader.inputs["Path"])
    geometry = loader.outputs[0]
    if sequence.extension == "obj":
        builder.next_column()
        realize = builder.add("GeometryNodeRealizeInstances")
        builder.link(geometry, realize.inputs["Geometry"])
        geometry = realize.outputs["Geometry"]

    if sequence.has_velocity:
        geometry = _build_velocity(builder, geometry)

    builder.next_column()
    smooth = builder.add("GeometryNodeSetShadeSmooth")
    builder.link(geometry, smooth.inputs[0])
    _finish_tree(builder, smooth.outputs[0], material)
    return tree


def _finish_tree(builder, geometry, material):
    """Ends a node group: `material` (when given) on `geometry`, then the group output."""
    if material is not None:
        builder.next_column()
        set_material = builder.add("GeometryNodeSetMaterial")
        set_material.inputs["Material"].default_value = material
        builder.link(geometry, set_material.inputs["Geometry"])
        geometry = set_material.outputs["Geometry"]
    builder.next_column()
    output = builder.add("NodeGroupOutput")
    builder.link(geometry, output.inputs[0])


def build_geometry_nodes_object(sequence, scene, material):
    """Create the object whose Geometry Nodes modifier plays the sequence."""
    mesh = bpy.data.meshes.new(OBJECT_NAME)
    obj = bpy.data.objects.new(OBJECT_NAME, mesh)
    scene_collection(scene, FLUID_COLLECTION).objects.link(obj)
    if material is not None:
        mesh.materials.append(material)
    modifier = obj.modifiers.new("rankine fluid", "NODES")
    modifier.node_group = build_node_group(sequence, material)
    return obj


def _import_file_as_objects(path, extension):
    """Import one mesh file with Blender's operator and return the new objects."""
    before = set(bpy.data.objects)
    if extension == "ply" and hasattr(bpy.ops.wm, "ply_import"):
        result = bpy.ops.wm.ply_import(filepath=path, forward_axis="Y", up_axis="Z")
    elif extension == "ply":
        result = bpy.ops.import_mesh.ply(filepath=path)
    elif hasattr(bpy.ops.wm, "obj_import"):
        result = bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    else:
        result = bpy.ops.import_scene.obj(filepath=path, axis_forward="Y", axis_up="Z")
    created = [obj for obj in bpy.data.objects if obj not in before]
    if "FINISHED" not in result or not created:
        raise FluidImportError(f"cannot read mesh file {path}: Blender's importer failed")
    return created


def object_fcurves(id_data):
    """Return the F-curves of the action of ``id_data`` (layered or legacy actions)."""
    animation = id_data.animation_data
    if animation is None or animation.action is None:
        return []
    action = animation.action
    try:
        from bpy_extras.anim_utils import action_get_channelbag_for_slot
    except ImportError:
        return list(action.fcurves)
    channelbag = action_get_channelbag_for_slot(action, animation.action_slot)
    return list(channelbag.fcurves) if channelbag is not None else []


def _key_visibility(obj, frame, hidden):
    """Keyframe ``hide_viewport`` and ``hide_render`` of ``obj`` at ``frame``."""
    obj.hide_viewport = hidden
    obj.hide_render = hidden
    obj.keyframe_insert("hide_viewport", frame=frame)
    obj.keyframe_insert("hide_render", frame=frame)


def _store_velocity(mesh):
    """Fallback path: the ``velocity`` vector attribute from the three float attributes."""
    if not all(name in mesh.attributes for name in VELOCITY_COMPONENTS):
        return
    count = len(mesh.vertices)
    values = [0.0] * (3 * count)
    for axis, name in enumerate(VELOCITY_COMPONENTS):
        component = [0.0] * count
        mesh.attributes[name].data.foreach_get("value", component)
        values[axis::3] = component
    velocity = mesh.attributes.new(VELOCITY_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
    velocity.data.foreach_set("vector", values)


def build_object_per_frame(sequence, scene, material):
    """Fallback: one object per file under an empty, keyed to show one per frame."""
    root = bpy.data.objects.new(OBJECT_NAME, None)
    fluid = scene_collection(scene, FLUID_COLLECTION)
    fluid.objects.link(root)
    numbers = sorted(sequence.frames)
    for index, frame in enumerate(numbers):
        following = numbers[index + 1] if index + 1 < len(numbers) else None
        for obj in _import_file_as_objects(sequence.frames[frame], sequence.extension):
            for collection in list(obj.users_collection):
                collection.objects.unlink(obj)
            fluid.objects.link(obj)
            obj.name = f"{OBJECT_NAME}_{frame:0{sequence.digits}d}"
            obj.parent = root
            mesh = obj.data
            if hasattr(mesh, "shade_smooth"):
                mesh.shade_smooth()
            else:
                mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
            if material is not None:
                mesh.materials.clear()
                mesh.materials.append(material)
            _store_velocity(mesh)
            if frame > sequence.first:
                _key_visibility(obj, frame - 1, True)
            _key_visibility(obj, frame, False)
            if following is not None:
                _key_visibility(obj, following, True)
            for curve in object_fcurves(obj):
                for point in curve.keyframe_points:
                    point.interpolation = "CONSTANT"
            shown = frame == sequence.first
            obj.hide_viewport = not shown
            obj.hide_render = not shown
    return root


def _check_first_frame(obj, sequence, scene):
    """Evaluate the first frame and raise if the import node could not read it."""
    scene.frame_set(sequence.first)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    modifier = obj.modifiers[0]
    errors = [warning.message for warning in getattr(modifier, "node_warnings", [])
              if warning.type == "ERROR"]
    mesh = evaluated.to_mesh()
    try:
        count = len(mesh.vertices)
    finally:
        evaluated.to_mesh_clear()
    expected = sequence.vertex_counts.get(sequence.first)
    path = sequence.frames[sequence.first]
    if errors or (expected is not None and count != expected):
        detail = "; ".join(errors) or f"{count} vertices loaded, file header has {expected}"
        raise FluidImportError(f"Blender could not load mesh file {path}: {detail}")


def export_alembic(path, scene=None):
    """Export the scene's frame range (fluid and solids) as one Alembic archive at ``path``,
    the render-evaluated meshes of every frame with their velocities."""
    scene = scene or bpy.context.scene
    path = os.path.abspath(os.path.expanduser(str(path)))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    result = bpy.ops.wm.alembic_export(filepath=path, start=scene.frame_start, end=scene.frame_end,
                                       evaluation_mode="RENDER", export_custom_properties=True)
    if "FINISHED" not in result or not os.path.exists(path):
        raise FluidImportError(f"Alembic export to {path} failed")
    return path


def _world_bounds(scene, frames):
    """Bounding box (low, high) of every visible mesh object over ``frames``."""
    low, high = [math.inf] * 3, [-math.inf] * 3
    for frame in frames:
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for obj in scene.objects:
            if obj.type != "MESH" or obj.hide_render:
                continue
            evaluated = obj.evaluated_get(depsgraph)
            for corner in evaluated.bound_box:
                world = evaluated.matrix_world @ mathutils.Vector(corner)
                for k in range(3):
                    low[k], high[k] = min(low[k], world[k]), max(high[k], world[k])
    if low[0] > high[0]:
        raise FluidImportError("nothing to frame: the scene has no visible mesh")
    return low, high


def frame_camera(scene, frames, size):
    """Add a camera that sees the box of every mesh over ``frames`` from the front and above
    (direction (0.55, -1, 0.65)), distance fitted to the box's bounding sphere; returns it."""
    low, high = _world_bounds(scene, frames)
    center = mathutils.Vector([(a + b) / 2.0 for a, b in zip(low, high)])
    radius = max(1e-3, (mathutils.Vector(high) - mathutils.Vector(low)).length / 2.0)
    data = bpy.data.cameras.new("rankine_preview")
    data.sensor_fit = "AUTO"
    camera = bpy.data.objects.new("rankine_preview", data)
    scene.collection.objects.link(camera)
    # The sensor fits the longer side; the shorter side's half angle bounds the view.
    half_angle = math.atan(math.tan(data.angle / 2.0) * min(size) / max(size))
    direction = mathutils.Vector((0.55, -1.0, 0.65)).normalized()
    camera.location = center + direction * (1.05 * radius / math.sin(half_angle))
    camera.rotation_euler = (center - camera.location).to_track_quat("-Z", "Y").to_euler()
    data.clip_end = 100.0 * radius
    scene.camera = camera
    return camera


def _contact_sheet(paths, out, columns=3):
    """Tile the images at ``paths`` (same size) into ``columns`` columns, top-left first."""
    import numpy

    images = [bpy.data.images.load(p) for p in paths]
    width, height = images[0].size
    rows = (len(images) + columns - 1) // columns
    sheet = numpy.ones((rows * height, columns * width, 4), dtype=numpy.float32)
    for k, image in enumerate(images):
        pixels = numpy.empty(width * height * 4, dtype=numpy.float32)
        image.pixels.foreach_get(pixels)
        row, column = k // columns, k % columns
        # Blender's pixel rows run bottom to top.
        y0 = (rows - 1 - row) * height
        sheet[y0:y0 + height, column * width:(column + 1) * width] = pixels.reshape(height, width, 4)
        bpy.data.images.remove(image)
    result = bpy.data.images.new("rankine_contact_sheet", columns * width, rows * height, alpha=True)
    result.pixels.foreach_set(sheet.ravel())
    result.filepath_raw = out
    result.file_format = "PNG"
    result.save()
    bpy.data.images.remove(result)
    return out


def render_preview(out_dir, scene=None, size=(320, 180), every=1, sheet_frames=6):
    """Render the flipbook and contact sheet described in the module help into ``out_dir``;
    returns (flipbook paths, contact sheet path)."""
    scene = scene or bpy.context.scene
    if every < 1:
        raise FluidImportError(f"--preview-every must be at least 1, got {every}")
    out_dir = os.path.abspath(os.path.expanduser(str(out_dir)))
    os.makedirs(out_dir, exist_ok=True)
    first, last = scene.frame_start, scene.frame_end
    frames = list(range(first, last + 1, every))
    sheet = sorted({first + round(k * (last - first) / max(1, sheet_frames - 1)) for k in range(sheet_frames)})
    render, shading = scene.render, scene.display.shading
    # Everything the preview changes, restored afterwards for a caller that keeps the scene.
    kept = {
        render: ["engine", "resolution_x", "resolution_y", "resolution_percentage", "filepath",
                 "use_stamp", "stamp_font_size"] + [f"use_stamp_{flag}" for flag in (
                     "date", "time", "render_time", "frame", "frame_range", "memory", "hostname",
                     "camera", "lens", "scene", "marker", "filename", "sequencer_strip", "note")],
        render.image_settings: ["file_format"],
        shading: ["light", "color_type", "show_cavity", "show_shadows", "show_backface_culling"],
        scene: ["camera"],
    }
    saved = {(owner, name): getattr(owner, name) for owner, names in kept.items() for name in names}
    current = scene.frame_current
    camera = None
    try:
        camera = frame_camera(scene, sorted({first, (first + last) // 2, last}), size)
        return _render_frames(scene, out_dir, size, frames, sheet)
    finally:
        for (owner, name), value in saved.items():
            setattr(owner, name, value)
        if camera is not None:
            data = camera.data
            bpy.data.objects.remove(camera)
            bpy.data.cameras.remove(data)
        scene.frame_set(current)


def _render_frames(scene, out_dir, size, frames, sheet):
    """Render ``frames`` (and the contact sheet's ``sheet`` frames) through the scene camera into
    ``out_dir``; returns (flipbook paths, contact sheet path)."""
    render = scene.render
    render.engine = "BLENDER_WORKBENCH"
    render.resolution_x, render.resolution_y = size
    render.resolution_percentage = 100
    shading = scene.display.shading
    shading.light, shading.color_type = "STUDIO", "MATERIAL"
    shading.show_cavity, shading.show_shadows = True, True
    # The tank's walls face the fluid: seen from outside, the near walls are culled and the
    # camera looks in.
    shading.show_backface_culling = True
    render.use_stamp = True
    for flag in ("date", "time", "render_time", "frame_range", "memory", "hostname", "camera",
                 "lens", "scene", "marker", "filename", "sequencer_strip", "note"):
        setattr(render, f"use_stamp_{flag}", False)
    render.use_stamp_frame = True
    render.stamp_font_size = max(10, size[1] // 14)
    render.image_settings.file_format = "PNG"
    paths = {}
    for frame in sorted(set(frames) | set(sheet)):
        scene.frame_set(frame)
        path = os.path.join(out_dir, f"frame_{frame:04d}.png")
        render.filepath = path
        bpy.ops.render.render(write_still=True)
        paths[frame] = path
    contact = _contact_sheet([paths[f] for f in sheet], os.path.join(out_dir, "contact_sheet.png"))
    for frame in set(paths) - set(frames):
        os.remove(paths.pop(frame))
    return [paths[f] for f in frames], contact


WHITEWATER_PATTERN = re.compile(r"^ww_(\d+)\.ply$")
WHITEWATER_COLLECTION = "whitewater"
WHITEWATER_TYPES = (("spray", 0, 0.6), ("foam", 1, 1.0), ("bubbles", 2, 0.5))
WHITEWATER_VELOCITY = ("vx", "vy", "vz")


def scan_whitewater(ww_dir):
    """The ``ww_NNNN.ply`` files of ``rankine whitewater`` in ``ww_dir`` as a sequence, or None."""
    directory = os.path.abspath(os.path.expanduser(str(ww_dir)))
    if not os.path.isdir(directory):
        return None
    files = {}
    for name in os.listdir(directory):
        match = WHITEWATER_PATTERN.match(name)
        if match:
            files[int(match.group(1))] = (os.path.join(directory, name), match.group(1))
    if not files:
        return None
    width = min(len(d) for _, d in files.values())
    sequence = MeshSequence(directory, "ply", width, {f: p for f, (p, _) in files.items()}, prefix="ww_")
    for frame in sorted(sequence.frames):
        header = read_ply_header(sequence.frames[frame])
        sequence.vertex_counts[frame] = header["vertices"]
        if frame == sequence.first:
            sequence.attributes = header["vertex_properties"]
            sequence.fps = _fps_from_comments(header["comments"])
    missing = [n for n in ("type", "lifetime") + WHITEWATER_VELOCITY if n not in sequence.attributes]
    if missing:
        raise FluidImportError(f"{sequence.frames[sequence.first]} is not a rankine whitewater frame (no {', '.join(missing)})")
    return sequence


def make_whitewater_material(name, brightness):
    """A white, slightly translucent material for one kind of diffuse particle."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.use_nodes = True
    bsdf = material.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (brightness, brightness, brightness, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.6
    material.diffuse_color = (brightness, brightness, brightness, 1.0)
    return material


def build_whitewater_group(sequence, kind, code, radius, material):
    """Geometry Nodes: Import PLY of the frame's ww file, the points of one type, Mesh to
    Points with ``radius`` (m), the ``velocity`` attribute for motion blur, the material."""
    tree = bpy.data.node_groups.new(f"rankine_whitewater_{kind}", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    builder = _TreeBuilder(tree)
    path = _build_frame_path(builder, sequence)
    builder.next_column()
    loader = builder.add("GeometryNodeImportPLY")
    builder.link(path, loader.inputs["Path"])
    builder.next_column()
    kind_attr = builder.add("GeometryNodeInputNamedAttribute", row=1, data_type="FLOAT", label="type")
    kind_attr.inputs["Name"].default_value = "type"
    builder.next_column()
    is_kind = builder.add("FunctionNodeCompare", row=1, data_type="FLOAT", operation="EQUAL", label=kind)
    is_kind.inputs["B"].default_value = float(code)
    is_kind.inputs["Epsilon"].default_value = 0.25
    builder.link(kind_attr.outputs["Attribute"], is_kind.inputs["A"])
    builder.next_column()
    separate = builder.add("GeometryNodeSeparateGeometry", domain="POINT")
    builder.link(loader.outputs[0], separate.inputs["Geometry"])
    builder.link(is_kind.outputs["Result"], separate.inputs["Selection"])
    builder.next_column()
    points = builder.add("GeometryNodeMeshToPoints", mode="VERTICES")
    points.inputs["Radius"].default_value = radius
    builder.link(separate.outputs["Selection"], points.inputs["Mesh"])
    geometry = _build_velocity(builder, points.outputs["Points"], WHITEWATER_VELOCITY)
    _finish_tree(builder, geometry, material)
    return tree


def import_whitewater(ww_dir, scene, *, radius, material=True):
    """One point-cloud object per diffuse type (spray, foam, bubbles) in a "whitewater"
    collection, each playing the ``ww_NNNN.ply`` sequence of ``ww_dir`` with Geometry Nodes,
    points of ``radius`` m.  Returns the objects (empty when there is no sequence)."""
    sequence = scan_whitewater(ww_dir)
    if sequence is None:
        return []
    if not geometry_nodes_supported("ply"):
        raise FluidImportError(f"this Blender ({bpy.app.version_string}) has no Import PLY node for whitewater")
    objects = []
    for kind, code, brightness in WHITEWATER_TYPES:
        mesh = bpy.data.meshes.new(f"whitewater_{kind}")
        obj = bpy.data.objects.new(f"whitewater_{kind}", mesh)
        scene_collection(scene, WHITEWATER_COLLECTION).objects.link(obj)
        mat = make_whitewater_material(f"rankine_{kind}", brightness) if material else None
        modifier = obj.modifiers.new(f"rankine {kind}", "NODES")
        modifier.node_group = build_whitewater_group(sequence, kind, code, radius, mat)
        objects.append(obj)
    return objects


def import_sequence(mesh_dir, out_blend=None, fps=None, *, material=True, relative=False,
                    method="auto", scene=None, motion_blur=True, alembic=None, whitewater=None,
                    whitewater_radius=None):
    """Import the mesh sequence in ``mesh_dir`` as one animated object.

    ``out_blend``: save the .blend there when given.  ``fps``: frame rate
    (default: the ``rankine fps`` header comment, else 24; fractional rates
    such as 29.97 use ``render.fps_base``).  ``material``: give the surface a
    water material.  ``relative``: write the mesh folder into the node tree
    as a ``//`` path relative to ``out_blend`` (needs ``out_blend``), so the
    .blend and the meshes can be moved together.  ``method``: ``auto``,
    ``geometry_nodes`` or ``objects`` (one object per frame).  ``scene``:
    target scene, default the context scene.  ``motion_blur``: switch on the
    scene's motion blur when the meshes carry velocities.  ``alembic``: also
    export the frame range as an Alembic archive at that path.  ``whitewater``:
    the folder of ``rankine whitewater``'s ``ww_NNNN.ply`` (default
    ``MESH_DIR/../whitewater`` when it exists), played as one point cloud per
    type; ``whitewater_radius``: their point radius in m (default the
    particles' ``rankine particle_radius`` halved).

    Returns the animated object: the Geometry Nodes object, or the empty that
    parents the per-frame objects.  Raises :class:`FluidImportError`.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    out_path = os.path.abspath(os.path.expanduser(str(out_blend))) if out_blend else None
    if relative and out_path is None:
        raise FluidImportError("relative paths need an output .blend file (out_blend)")
    sequence = scan_sequence(mesh_dir)
    scene = scene or bpy.context.scene

    if method == "auto":
        method = "geometry_nodes" if geometry_nodes_supported(sequence.extension) else "objects"
    if method == "geometry_nodes" and not geometry_nodes_supported(sequence.extension):
        raise FluidImportError(
            f"this Blender ({bpy.app.version_string}) has no Import {sequence.extension.upper()} node"
        )

    set_scene_timing(scene, sequence.first, sequence.last, fps or sequence.fps or DEFAULT_FPS)
    water = make_water_material(foam=sequence.has_vorticity) if material else None
    if motion_blur and sequence.has_velocity:
        scene.render.use_motion_blur = True
    if method == "geometry_nodes":
        obj = build_geometry_nodes_object(sequence, scene, water)
    else:
        obj = build_object_per_frame(sequence, scene, water)
    import_solids(sequence.directory, scene, material=material)
    ww_dir = whitewater or os.path.join(os.path.dirname(sequence.directory), "whitewater")
    if whitewater is not None and scan_whitewater(ww_dir) is None:
        raise FluidImportError(f"no ww_NNNN.ply files in whitewater folder {ww_dir}")
    ww_sequence = scan_whitewater(ww_dir)
    if ww_sequence is not None:
        radius = whitewater_radius
        if radius is None:
            header = read_ply_header(ww_sequence.frames[ww_sequence.first])
            r = next((c.split()[2] for c in header["comments"] if c.startswith("rankine particle_radius")), "0.01")
            radius = 0.5 * float(r)
        import_whitewater(ww_dir, scene, radius=radius, material=material)

    if method == "geometry_nodes":
        _check_first_frame(obj, sequence, scene)
        if relative:
            set_mesh_folder(obj, bpy.path.relpath(sequence.directory, start=os.path.dirname(out_path)))
    if out_path is not None:
        os.makedirs(os.path.dirname(out_path), exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=out_path)
    if alembic is not None:
        export_alembic(alembic, scene)
    return obj


def _remove_startup_meshes():
    """Delete the mesh objects of Blender's startup scene (the default cube)."""
    for obj in [obj for obj in bpy.data.objects if obj.type == "MESH"]:
        bpy.data.objects.remove(obj)


def parse_args(argv):
    """Parse the command line arguments (those after ``--`` under Blender)."""
    parser = argparse.ArgumentParser(
        prog="blender -b --python import_fluid.py --",
        description="Import a rankine fluid_NNNN.ply/.obj sequence as one animated object and save a .blend.",
    )
    parser.add_argument("mesh_dir", help="folder holding fluid_NNNN.ply or fluid_NNNN.obj files")
    parser.add_argument("out_blend", help=".blend file to write")
    parser.add_argument("--fps", type=float, default=None,
                        help="frame rate (default: 'comment rankine fps' of the files, else 24)")
    parser.add_argument("--material", action=argparse.BooleanOptionalAction, default=True,
                        help="apply the water material (default: yes)")
    parser.add_argument("--relative", action="store_true",
                        help="store the mesh folder relative to the .blend file")
    parser.add_argument("--method", choices=METHODS, default="auto",
                        help="geometry_nodes (Blender 4.5+), objects (one object per frame), or auto")
    parser.add_argument("--motion-blur", action=argparse.BooleanOptionalAction, default=True,
                        help="switch on motion blur when the meshes carry velocities (default: yes)")
    parser.add_argument("--alembic", default=None, metavar="OUT.abc",
                        help="also export fluid and solids over the frame range as one Alembic archive")
    parser.add_argument("--whitewater", default=None, metavar="DIR",
                        help="ww_NNNN.ply folder of rankine whitewater (default: MESH_DIR/../whitewater when present)")
    parser.add_argument("--whitewater-radius", type=float, default=None, metavar="M",
                        help="point radius of the whitewater particles in m (default: half the particle radius)")
    parser.add_argument("--preview", default=None, metavar="DIR",
                        help="render a Workbench flipbook and DIR/contact_sheet.png")
    parser.add_argument("--preview-size", default="320x180", metavar="WxH",
                        help="flipbook size in pixels (default 320x180)")
    parser.add_argument("--preview-every", type=int, default=1, metavar="N",
                        help="render every N-th frame (default 1)")
    return parser.parse_args(argv)


def main(argv=None):
    """Command line entry point; returns the process exit code.

    When Blender started from its startup file (no .blend given on its
    command line), the default cube is removed first.
    """
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parse_args(argv)
    if not bpy.data.filepath:
        _remove_startup_meshes()
    try:
        import_sequence(args.mesh_dir, args.out_blend, args.fps, material=args.material,
                        relative=args.relative, method=args.method, motion_blur=args.motion_blur,
                        alembic=args.alembic, whitewater=args.whitewater,
                        whitewater_radius=args.whitewater_radius)
        if args.preview is not None:
            try:
                size = tuple(int(v) for v in args.preview_size.lower().split("x"))
            except ValueError:
                size = ()
            if len(size) != 2 or min(size) < 16 or max(size) > 4096:
                raise FluidImportError(f"--preview-size must be WxH between 16 and 4096, got {args.preview_size!r}")
            render_preview(args.preview, size=size, every=args.preview_every)
    except FluidImportError as err:
        print(f"import_fluid: error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
