"""Writes the SPlisHSPlasH particle files of tests/data/foreign/ with the real program.

A 0.3 x 0.25 x 0.2 m block of water (r = 12.5 mm) falls in a closed 0.6 x 0.4 x 0.3 m tank
(SPlisHSPlasH is Y-up) for 0.12 s, exported by SPlisHSPlasH itself as partio BGEO and legacy
VTK at 25 fps with the velocity attribute; this script keeps frame 3 (t = 0.12 s) of each:
splishsplash_3.bgeo.gz (partio's file as written: partio gzips its .bgeo), splishsplash_3.bgeo
(the same, uncompressed, as Houdini writes it) and splishsplash_3.vtk. Run with the peers' venv (pysplishsplash 2.19.0 from PyPI), optionally into another folder
(tests/foreign/run.sh does that in CI and runs the tests on the fresh files):

  LD_PRELOAD=$(ldconfig -p | awk '/libGLdispatch.so.0 /{print $NF; exit}') OMP_NUM_THREADS=2 \
      target/peers/venv/bin/python tests/data/foreign/make_splishsplash.py [OUT_DIR]
"""

import glob
import gzip
import json
import os
import shutil
import sys
import tempfile

import pysplishsplash as sph

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "pipelines", "studies", "peers"))
from splishsplash_study import UNIT_BOX  # noqa: E402  (the peers' closed unit box, one copy)


def main():
    work = tempfile.mkdtemp(prefix="rankine-splish-")
    box = os.path.join(work, "UnitBox.obj")
    with open(box, "w") as f:
        f.write(UNIT_BOX)
    r = 0.0125
    scene = {
        "Configuration": {
            "stopAt": 0.121, "pause": False, "particleRadius": r, "simulationMethod": 4,
            "boundaryHandlingMethod": 0, "gravitation": [0.0, -9.81, 0.0], "cflMethod": 1,
            "timeStepSize": 0.002, "enableZSort": True, "numberOfStepsPerRenderUpdate": 1,
            "enablePartioExport": True, "enableVTKExport": True, "dataExportFPS": 25,
            "particleAttributes": "velocity",
        },
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": 0.01}}],
        "RigidBodies": [{"geometryFile": box, "translation": [0.3, 0.2, 0.15], "rotationAxis": [1, 0, 0],
                         "rotationAngle": 0, "scale": [0.6, 0.4, 0.3], "isDynamic": False, "isWall": True,
                         "samplingMode": 1, "mapInvert": True, "mapThickness": 0.0,
                         "mapResolution": [30, 20, 15]}],
        "FluidBlocks": [{"denseMode": 0, "start": [0.025, 0.025, 0.025], "end": [0.325, 0.275, 0.225],
                         "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    base = sph.Exec.SimulatorBase()
    base.init(["make", "--no-gui", "--no-initial-pause", "--no-cache", "--output-dir", work, path], "make")
    base.setUseGUI(False)
    base.initSimulation()
    base.runSimulation()
    base.cleanup()
    bgeo = sorted(glob.glob(os.path.join(work, "partio", "*_3.bgeo")))
    vtk = sorted(glob.glob(os.path.join(work, "vtk", "*_3.vtk")))
    if len(bgeo) != 1 or len(vtk) != 1:
        print(f"expected one frame-3 file of each kind, found {bgeo} {vtk}", file=sys.stderr)
        for root, _, files in os.walk(work):
            print(root, files, file=sys.stderr)
        return 1
    # partio writes .bgeo gzip-compressed: keep it as .bgeo.gz, and its content as the plain
    # (uncompressed) .bgeo that Houdini also writes.
    out = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else HERE
    os.makedirs(out, exist_ok=True)
    shutil.copy(bgeo[0], os.path.join(out, "splishsplash_3.bgeo.gz"))
    with gzip.open(bgeo[0], "rb") as src, open(os.path.join(out, "splishsplash_3.bgeo"), "wb") as dst:
        shutil.copyfileobj(src, dst)
    shutil.copy(vtk[0], os.path.join(out, "splishsplash_3.vtk"))
    shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
