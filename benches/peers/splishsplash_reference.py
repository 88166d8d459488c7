#!/usr/bin/env python3
"""Runs the reference dam break in SPlisHSPlasH (PyPI `pysplishsplash`) headless and prints one
JSON line with what `cargo bench --bench sim_reference` compares against.

usage: splishsplash_reference.py OUTDIR [--method iisph|dfsph] [--end-time S] [--radius R]

The scene mirrors scenes/dam_break.toml in SPlisHSPlasH's conventions (y up): a closed tank
1.6 x 0.67 x 0.6 m, a water block 0.6 x 0.5 x 0.6 m at the x-min end one particle diameter away
from the walls, Akinci 2012 boundaries, standard viscosity 0.01, fixed dt 1 ms, IISPH with
maxError 0.1 % (SPlisHSPlasH's unit is percent), 2..100 iterations. Threads: OMP_NUM_THREADS.
The pysplishsplash wheel needs the system libGLdispatch preloaded (the caller sets LD_PRELOAD).
"""
import argparse, json, os, sys, time

import numpy as np
import pysplishsplash as sph

# The unit box mesh is shared with the study's peer script.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "pipelines", "studies", "peers"))
from splishsplash_study import UNIT_BOX  # noqa: E402


def scene(box_obj, method, radius, end_time):
    gap = 2 * radius
    return {
        "Configuration": {
            "stopAt": end_time, "pause": False, "particleRadius": radius,
            "simulationMethod": {"iisph": 3, "dfsph": 4}[method],
            "boundaryHandlingMethod": 0, "gravitation": [0.0, -9.81, 0.0],
            "timeStepSize": 0.001, "cflMethod": 0, "enableZSort": True,
            "numberOfStepsPerRenderUpdate": 1, "enablePartioExport": False, "enableVTKExport": False,
            "IISPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1},
            "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1,
                      "maxIterationsV": 100, "maxErrorV": 0.1, "enableDivergenceSolver": True},
        },
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": 0.01}, "surfaceTensionMethod": 0, "vorticityMethod": 0}],
        "RigidBodies": [{"geometryFile": box_obj, "translation": [0.0, 0.335, 0.0], "rotationAxis": [1, 0, 0],
                         "rotationAngle": 0, "scale": [1.6, 0.67, 0.6], "isDynamic": False, "isWall": True,
                         "samplingMode": 1, "mapInvert": True, "mapThickness": 0.0, "mapResolution": [40, 20, 20]}],
        "FluidBlocks": [{"denseMode": 0, "start": [-0.8 + gap, gap, -0.3 + gap], "end": [-0.2, 0.5 + gap, 0.3 - gap],
                         "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir")
    ap.add_argument("--method", default="iisph", choices=["iisph", "dfsph"])
    ap.add_argument("--end-time", type=float, default=1.0)
    ap.add_argument("--radius", type=float, default=0.01)
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    box = os.path.join(a.outdir, "UnitBox.obj")
    with open(box, "w") as f:
        f.write(UNIT_BOX)
    path = os.path.join(a.outdir, "scene.json")
    with open(path, "w") as f:
        json.dump(scene(box, a.method, a.radius, a.end_time), f, indent=1)

    base = sph.Exec.SimulatorBase()
    base.init(["peer", "--no-gui", "--no-initial-pause", "--no-cache", "--output-dir", a.outdir, path], "peer")
    base.setUseGUI(False)
    rec = {"steps": 0, "iterations": 0, "max_rho": 0.0, "avg_err_sum": 0.0, "samples": 0}

    def on_step():
        sim = sph.Simulation.getCurrent()
        ts = sim.getTimeStep()
        rec["steps"] += 1
        if sim.getSimulationMethod() == 3:
            rec["iterations"] += ts.getNumIterations()
        else:
            rec["iterations"] += ts.getValueUInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS)
        # Density every 50 steps (reading the buffer every step would distort the timing).
        if rec["steps"] % 50 == 0:
            fm = sim.getFluidModel(0)
            n = fm.numActiveParticles()
            rho = np.array(fm.getFieldBuffer("density"), copy=True)[:n] / fm.getDensity0()
            rec["max_rho"] = max(rec["max_rho"], float(rho.max()))
            rec["avg_err_sum"] += float(np.maximum(rho - 1.0, 0.0).mean())
            rec["samples"] += 1

    base.setTimeStepCB(on_step)
    base.initSimulation()
    t0 = time.perf_counter()
    base.runSimulation()
    wall = time.perf_counter() - t0
    sim = sph.Simulation.getCurrent()
    n = sim.getFluidModel(0).numActiveParticles()
    nb = sum(sim.getBoundaryModel(i).numberOfParticles() for i in range(sim.numberOfBoundaryModels()))
    out = {
        "tool": "SPlisHSPlasH " + a.method.upper(), "fluid_particles": n, "boundary_particles": nb,
        "steps": rec["steps"], "wall_s": wall,
        "ns_per_particle_step": wall / max(rec["steps"] * n, 1) * 1e9,
        "iterations": rec["iterations"] / max(rec["steps"], 1),
        "max_density_error_sampled": rec["max_rho"] - 1.0,
        "avg_density_error_sampled": rec["avg_err_sum"] / max(rec["samples"], 1),
    }
    print("RESULT " + json.dumps(out), flush=True)
    base.cleanup()


if __name__ == "__main__":
    main()
