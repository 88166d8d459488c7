#!/usr/bin/env python3
"""Runs one rankine study scene in SPlisHSPlasH (PyPI `pysplishsplash`) headless and prints one
line `RESULT {json}` with what `rankine study` puts on its speed-accuracy chart.

usage: splishsplash_study.py SPEC.json OUTDIR

SPEC (written by `rankine study`, rankine's z-up coordinates): particle_radius, rest_density,
viscosity (SPlisHSPlasH "Standard viscosity", m^2/s), fluid_min, fluid_max, container_min,
container_max, end_time, fps, method ("iisph" | "dfsph"), tolerance (fraction of rho0),
cfl_factor (rankine's lambda in dt = lambda 2r / max|v|), dt_min, dt_max, front_axis,
front_origin.

SPlisHSPlasH is y-up: rankine (x, y, z) maps to its (x, z, y). Its CFL is
dt = cflFactor 0.4 (2r) / max|v|, so cflFactor = lambda / 0.4. Timing covers the stepping;
the front and the density are read at every output frame (every 1/fps s of simulated time),
which is also how rankine's frame-sampled numbers in the same chart are taken.
The wheel needs the system libGLdispatch preloaded (rankine sets LD_PRELOAD).
"""
import json, os, sys, time

import numpy as np
import pysplishsplash as sph

UNIT_BOX = """v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""


def yup(p):
    return [p[0], p[2], p[1]]


def main():
    spec = json.load(open(sys.argv[1]))
    # SPlisHSPlasH resolves a relative scene path against its own executable's folder.
    out = os.path.abspath(sys.argv[2])
    os.makedirs(out, exist_ok=True)
    box = os.path.join(out, "UnitBox.obj")
    with open(box, "w") as f:
        f.write(UNIT_BOX)
    r = spec["particle_radius"]
    cmin, cmax = yup(spec["container_min"]), yup(spec["container_max"])
    fmin, fmax = yup(spec["fluid_min"]), yup(spec["fluid_max"])
    centre = [(a + b) / 2 for a, b in zip(cmin, cmax)]
    size = [b - a for a, b in zip(cmin, cmax)]
    err_percent = 100.0 * spec["tolerance"]
    scene = {
        "Configuration": {
            "stopAt": spec["end_time"], "pause": False, "particleRadius": r,
            "simulationMethod": {"iisph": 3, "dfsph": 4}[spec["method"]],
            "boundaryHandlingMethod": 0, "gravitation": [0.0, -9.81, 0.0],
            "cflMethod": 1, "cflFactor": spec["cfl_factor"] / 0.4,
            "cflMinTimeStepSize": spec["dt_min"], "cflMaxTimeStepSize": spec["dt_max"],
            "timeStepSize": spec["dt_max"], "enableZSort": True,
            "numberOfStepsPerRenderUpdate": 1, "enablePartioExport": False, "enableVTKExport": False,
            "IISPH": {"minIterations": 2, "maxIterations": 100, "maxError": err_percent},
            "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": err_percent,
                      "maxIterationsV": 100, "maxErrorV": 0.1, "enableDivergenceSolver": True},
        },
        "Materials": [{"id": "Fluid", "density0": spec["rest_density"], "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": spec["viscosity"]},
                       "surfaceTensionMethod": 0, "vorticityMethod": 0}],
        "RigidBodies": [{"geometryFile": box, "translation": centre, "rotationAxis": [1, 0, 0],
                         "rotationAngle": 0, "scale": size, "isDynamic": False, "isWall": True,
                         "samplingMode": 1, "mapInvert": True, "mapThickness": 0.0,
                         "mapResolution": [40, 20, 20]}],
        "FluidBlocks": [{"denseMode": 0, "start": fmin, "end": fmax,
                         "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }
    path = os.path.join(out, "scene.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)

    axis = [0, 2, 1][spec["front_axis"]]
    base = sph.Exec.SimulatorBase()
    base.init(["peer", "--no-gui", "--no-initial-pause", "--no-cache", "--output-dir", out, path], "peer")
    base.setUseGUI(False)
    rec = {"steps": 0, "iterations": 0, "particle_steps": 0, "max_rho": 0.0, "front": [],
           "next": 0.0}

    def sample(sim, t):
        fm = sim.getFluidModel(0)
        n = fm.numActiveParticles()
        rho = np.array(fm.getFieldBuffer("density"), copy=True)[:n] / fm.getDensity0()
        x = np.array(fm.getFieldBuffer("position"), copy=True).reshape(-1, 3)[:n]
        rec["max_rho"] = max(rec["max_rho"], float(rho.max()))
        rec["front"].append((t, float(x[:, axis].max()) + r - spec["front_origin"]))

    def on_step():
        sim = sph.Simulation.getCurrent()
        ts = sim.getTimeStep()
        rec["steps"] += 1
        rec["particle_steps"] += sim.getFluidModel(0).numActiveParticles()
        if sim.getSimulationMethod() == 3:
            rec["iterations"] += ts.getNumIterations()
        else:
            rec["iterations"] += ts.getValueUInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS)
        t = sph.TimeManager.getCurrent().getTime()
        if t >= rec["next"] - 1e-9:
            sample(sim, t)
            rec["next"] += 1.0 / spec["fps"]

    base.setTimeStepCB(on_step)
    base.initSimulation()
    rec["next"] = 1.0 / spec["fps"]
    t0 = time.perf_counter()
    base.runSimulation()
    wall = time.perf_counter() - t0
    sim = sph.Simulation.getCurrent()
    n = sim.getFluidModel(0).numActiveParticles()
    result = {
        "tool": "SPlisHSPlasH " + spec["method"].upper(), "particles": n, "steps": rec["steps"],
        "wall_s": wall, "simulated_s": sph.TimeManager.getCurrent().getTime(),
        "ns_per_particle_step": wall / max(rec["particle_steps"], 1) * 1e9,
        "iterations": rec["iterations"] / max(rec["steps"], 1),
        "max_density_error": rec["max_rho"] - 1.0, "front": rec["front"],
    }
    print("RESULT " + json.dumps(result), flush=True)
    base.cleanup()


if __name__ == "__main__":
    main()
