"""Write the small OpenVDB test files that rankine's VDB import is tested on.

How to run (from the repository root):

    target/bpy-venv/bin/python scenes/assets/make_vdb.py OUT_DIR

and then move the files where the repository keeps them:

    target/bpy-venv/bin/python scenes/assets/make_vdb.py /tmp/vdb
    cp /tmp/vdb/sphere_level_set.vdb scenes/assets/
    cp /tmp/vdb/bad_*.vdb tests/data/bad_geometry/

Which OpenVDB Python module: the bpy==5.0.1 wheel in target/bpy-venv bundles
OpenVDB 12.0 as a nanobind module, but it is NOT on sys.path, not even after
`import bpy` (neither `openvdb` nor `pyopenvdb` imports). It lives in
`site-packages/bpy/5.0/python/lib/python3.11/site-packages/openvdb.*.so`; this
script puts that folder on sys.path (importing bpy itself is not needed: the
module finds libopenvdb.so through its RUNPATH). Without the bpy venv, any
Python with an `openvdb` or `pyopenvdb` module is tried, e.g. Debian's
`apt-get install python3-openvdb` (OpenVDB 10) with /usr/bin/python3 (that
fallback has not been tried). The files' bytes differ from run to run (each
file carries a random GUID); their grids do not.

Files written (each a few hundred kB at most):

- sphere_level_set.vdb  FloatGrid "surface", grid class level set: narrow-band
  signed distance of a sphere, radius 0.1 m, centre (0, 0, 0), voxel size
  0.005 m, half width 3 voxels (background 0.015 m), uniform-scale transform.
  The good file: scenes/assets/.
- bad_half_float.vdb    the same grid saved with half-float precision
  (saveFloatAsHalf; grid type Tree_float_5_4_3_HalfFloat, metadata
  is_saved_as_half_float = true). vdb-rs 0.6 fails on it with
  InvalidNodeMetadata(255): must be refused.
- bad_affine.vdb        the same grid with a transform rotated 30 degrees about
  Z (AffineMap), which vdb-rs 0.6 panics on ("Not supported AffineMap"): must
  be refused.
- bad_vector.vdb        a Vec3SGrid "velocity" with a few active voxels, which
  vdb-rs 0.6 reads as a float grid without error but with no voxels: must be
  refused.
The bad files go in tests/data/bad_geometry/.
"""

import math
import os
import sys


def import_openvdb():
    """Return the OpenVDB Python module: bpy's bundled one first, then any installed one."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for bpy_dir in spec.submodule_search_locations:
            # bpy/<blender version>/python/lib/python3.X/site-packages/openvdb*.so
            for version in sorted(os.listdir(bpy_dir)):
                lib = os.path.join(bpy_dir, version, "python", "lib")
                if not os.path.isdir(lib):
                    continue
                for py in sorted(os.listdir(lib)):
                    site = os.path.join(lib, py, "site-packages")
                    if os.path.isdir(site) and any(
                        f.startswith("openvdb") for f in os.listdir(site)
                    ):
                        sys.path.append(site)
    for name in ("openvdb", "pyopenvdb"):
        try:
            return __import__(name)
        except ImportError:
            pass
    sys.exit(
        "make_vdb.py: no OpenVDB Python module found; run it with "
        "target/bpy-venv/bin/python (bpy==5.0.1) or install python3-openvdb"
    )


vdb = import_openvdb()

RADIUS = 0.1  # m
VOXEL = 0.005  # m
HALF_WIDTH = 3.0  # voxels


def sphere():
    grid = vdb.createLevelSetSphere(
        radius=RADIUS, center=(0.0, 0.0, 0.0), voxelSize=VOXEL, halfWidth=HALF_WIDTH
    )
    grid.name = "surface"
    grid.gridClass = vdb.GridClass.LEVEL_SET
    # createLevelSetSphere takes voxelSize as a C++ float, which would store 0.004999999888 m;
    # give the grid an exact 0.005 m uniform-scale transform (index (i,j,k) = voxel centre at
    # world (i,j,k) * 0.005).
    grid.transform = vdb.createLinearTransform(voxelSize=VOXEL)
    return grid


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)

    good = sphere()
    vdb.write(os.path.join(out, "sphere_level_set.vdb"), grids=[good])

    half = sphere()
    half.saveFloatAsHalf = True
    vdb.write(os.path.join(out, "bad_half_float.vdb"), grids=[half])

    affine = sphere()
    a = math.radians(30.0)
    c, s = math.cos(a) * VOXEL, math.sin(a) * VOXEL
    # Row-vector convention: the last row is the translation.
    affine.transform = vdb.createLinearTransform(
        [[c, s, 0.0, 0.0], [-s, c, 0.0, 0.0], [0.0, 0.0, VOXEL, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )
    vdb.write(os.path.join(out, "bad_affine.vdb"), grids=[affine])

    vec = vdb.Vec3SGrid()
    vec.name = "velocity"
    vec.transform = vdb.createLinearTransform(voxelSize=VOXEL)
    acc = vec.getAccessor()
    for ijk, v in [((0, 0, 0), (1.0, 2.0, 3.0)), ((1, 0, 0), (4.0, 5.0, 6.0)), ((5, 7, -3), (-1.0, 0.5, 0.25))]:
        acc.setValueOn(ijk, v)
    vdb.write(os.path.join(out, "bad_vector.vdb"), grids=[vec])

    for name in ("sphere_level_set", "bad_half_float", "bad_affine", "bad_vector"):
        path = os.path.join(out, name + ".vdb")
        grid = vdb.read(path, "velocity" if name == "bad_vector" else "surface")
        map_name = grid.transform.typeName
        map_name = map_name() if callable(map_name) else map_name  # a method in OpenVDB 10
        print(
            f"{path}: {os.path.getsize(path)} bytes, {grid.valueTypeName}, "
            f"class {grid.gridClass}, {grid.activeVoxelCount()} active voxels, "
            f"map {map_name}, background {grid.background}"
        )


if __name__ == "__main__":
    main()
