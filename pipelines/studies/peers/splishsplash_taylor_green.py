#!/usr/bin/env python3
"""Runs the Taylor-Green box of rankine's tests/taylor_green.rs in SPlisHSPlasH (PyPI
`pysplishsplash`) headless and prints one line `RESULT {json}` per method: E(t)/E(0) at the
sample times and the wall time, so the two tools' dissipation can be compared side by side.

usage: splishsplash_taylor_green.py OUTDIR [CELL_D] [METHODS] [flush|inset]
  CELL_D   cell side in particle diameters (default 20; one vortex per cell, one cell)
  METHODS  comma list of iisph, iisph_liu2021, iisph_micropolar, dfsph (default: all)
  flush    the fluid fills the box, as in rankine's test (default); inset: a gap of one
           particle radius to every wall, as SPlisHSPlasH's own examples are set up (the fluid
           then floats free of the walls, so it is not the same problem)

Setup (as in the rankine test): r = 5 mm, a closed free-slip box L x L x 6d, zero gravity,
SPlisHSPlasH "Standard viscosity" nu = 0.002 m^2/s, fixed dt = 2.5 ms, IISPH/DFSPH max error
0.1 %, u = U sin(kx) cos(ky), v = -U cos(kx) sin(ky), k = pi / L, U = 0.1 m/s. SPlisHSPlasH is
y-up: rankine's (x, y, z) is its (x, z, y), so the vortex turns in its x-z plane. Liu et al. 2021
(VorticityRefinement_Liu2021, the Rankine paper authors' follow-up) and micropolar SPH run at
SPlisHSPlasH's defaults. The wheel needs the system libGLdispatch preloaded:
  LD_PRELOAD=$(ldconfig -p | awk '/libGLdispatch.so.0 /{print $NF; exit}') OMP_NUM_THREADS=2 \\
  target/peers/venv/bin/python pipelines/studies/peers/splishsplash_taylor_green.py out/peer_tg
"""
import json, math, os, sys, time

import numpy as np
import pysplishsplash as sph

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from splishsplash_study import UNIT_BOX  # noqa: E402  (the same closed unit box)

R, U, NU, DT = 0.005, 0.1, 0.002, 0.0025
TIMES = [0.25, 0.5, 0.75, 1.0]
METHODS = {
    "iisph": (3, 0),
    "iisph_liu2021": (3, 3),
    "iisph_micropolar": (3, 1),
    "dfsph": (4, 0),
}


def run(out, cell, name, inset):
    method, vorticity = METHODS[name]
    d = 2 * R
    side, depth = cell * d, 6 * d
    out = os.path.join(os.path.abspath(out), name)
    os.makedirs(out, exist_ok=True)
    box = os.path.join(out, "UnitBox.obj")
    with open(box, "w") as f:
        f.write(UNIT_BOX)
    size = [side, depth, side]
    gap = R if inset else 0.0
    scene = {
        "Configuration": {
            "stopAt": TIMES[-1] + 0.5 * DT, "pause": False, "particleRadius": R,
            "simulationMethod": method, "boundaryHandlingMethod": 0,
            "gravitation": [0.0, 0.0, 0.0], "cflMethod": 0, "timeStepSize": DT,
            "enableZSort": True, "numberOfStepsPerRenderUpdate": 1,
            "enablePartioExport": False, "enableVTKExport": False,
            "IISPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1},
            "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1,
                      "maxIterationsV": 100, "maxErrorV": 0.1, "enableDivergenceSolver": True},
        },
        "Materials": [{"id": "Fluid", "density0": 1000.0, "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": NU}, "surfaceTensionMethod": 0,
                       "vorticityMethod": vorticity}],
        "RigidBodies": [{"geometryFile": box, "translation": [s / 2 for s in size],
                         "rotationAxis": [1, 0, 0], "rotationAngle": 0, "scale": size,
                         "isDynamic": False, "isWall": True, "samplingMode": 1, "mapInvert": True,
                         "mapThickness": 0.0, "mapResolution": [40, 20, 40]}],
        # The whole box. SPlisHSPlasH's sampling of the block gives one layer fewer per axis than
        # rankine's (19 x 19 x 5 for the 20 d cell against 20 x 20 x 6): close, not identical.
        "FluidBlocks": [{"denseMode": 0, "start": [gap] * 3, "end": [s - gap for s in size],
                         "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }
    path = os.path.join(out, "scene.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    base = sph.Exec.SimulatorBase()
    base.init(["peer", "--no-gui", "--no-initial-pause", "--no-cache", "--output-dir", out, path],
              "peer")
    base.setUseGUI(False)
    base.initSimulation()
    fm = sph.Simulation.getCurrent().getFluidModel(0)
    n = fm.numActiveParticles()
    x = np.array(fm.getFieldBuffer("position"), copy=False).reshape(-1, 3)[:n]
    v = np.array(fm.getFieldBuffer("velocity"), copy=False).reshape(-1, 3)[:n]
    k = math.pi / side
    v[:, 0] = U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 2])
    v[:, 1] = 0.0
    v[:, 2] = -U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 2])
    e0 = float((v * v).sum())
    rec = {"next": 0, "energy": [], "steps": 0}

    def on_step():
        rec["steps"] += 1
        t = sph.TimeManager.getCurrent().getTime()
        if rec["next"] < len(TIMES) and t >= TIMES[rec["next"]] - 1e-6:
            vel = np.array(fm.getFieldBuffer("velocity"), copy=False).reshape(-1, 3)[:n]
            rec["energy"].append((t, float((vel * vel).sum()) / e0,
                                  math.exp(-4.0 * NU * k * k * TIMES[rec["next"]])))
            rec["next"] += 1

    base.setTimeStepCB(on_step)
    t0 = time.perf_counter()
    base.runSimulation()
    wall = time.perf_counter() - t0
    simulated = sph.TimeManager.getCurrent().getTime()
    print("RESULT " + json.dumps({
        "tool": "SPlisHSPlasH", "method": name, "cell_d": cell, "inset": inset, "particles": n,
        "steps": rec["steps"], "wall_s": wall, "simulated_s": simulated,
        "wall_per_simulated_second": wall / simulated, "energy": rec["energy"]}), flush=True)
    base.cleanup()


def main():
    out = sys.argv[1]
    cell = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    names = sys.argv[3].split(",") if len(sys.argv) > 3 else list(METHODS)
    inset = len(sys.argv) > 4 and sys.argv[4] == "inset"
    for name in names:
        run(out, cell, name, inset)


if __name__ == "__main__":
    main()
