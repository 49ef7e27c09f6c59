#!/usr/bin/env python3
"""Side-by-side benchmark: taisph against LAMMPS's SPH package and PySPH on the same 2-D dam break.

    python benchmarks/peers/run_peers.py [--steps 1000] [--repeat 3] [--dx 0.01] [--out results.csv]
    python benchmarks/peers/run_peers.py --dim 3 [--steps 40] [--repeat 3] [--out results_3d.csv]

Geometry (PySPH's ``dam_break_2d``): a water column 1 wide and 2 high at the left of a tank 4 wide,
dx = 0.01 (20,000 fluid particles) plus wall particles; each code runs the same number of steps
from rest. The peers live in their own virtual environment, ``benchmarks/peers/.venv``, made by
this script on first use (``pip install lammps pysph``; LAMMPS's library needs ``libmpi.so.12``,
which Debian's ``mpich`` package provides as ``libmpich.so.12``: the script links it under that
name in a private folder). They are never dependencies of taisph.

Rows: taisph f32/f64 (all cores as Taichi threads, and as ``--ranks`` MPI ranks), taisph f32 on
one thread (against LAMMPS on one rank), LAMMPS on 1 rank and on ``--ranks`` ranks (slabs along x with
``balance``/``fix balance`` shift x, since all the water starts on the left), PySPH's example with
and without ``--openmp``. Columns: code, particles, steps, wall seconds of the stepping loop, total
wall seconds (start-up/compile included), particle-steps/s excluding and including start-up, peak
RSS of the largest process, and each rate over taisph f32's. A median over ``--repeat`` runs.

What each code does per step differs (listed in ``NOTES``): compare rates, not physics.

``--dim 3`` is the second row set (issue 7): taisph on ``taisph.bench.CASES[3]`` (the 3-D dam
break, column 1 x 1 x 2 in a tank 4 x 1, dx = 1/37: 101,306 fluid + 147,072 wall particles),
LAMMPS on the same geometry (``lammps_input_3d``, 248,378 atoms), and PySPH's ``dam_break_3d``
example (SPHERIC test 2, a different tank with an obstacle) at ``--pysph-dx`` 0.0188, the spacing
that gives it 99,905 fluid particles (157,751 with its boundary and obstacle). Every code runs
the same number of steps (``--max-steps`` for PySPH, whose example steps adaptively), not the
same simulated time. SPH_Taichi, named by the issue, is not on PyPI and cannot be fetched here;
the table says so instead of carrying a row for it.

The 3-D set also runs SPlisHSPlasH's WCSPH (``pip install pysplishsplash`` into the peers'
environment; issue 19) on 1 and ``--ranks`` OpenMP threads, on taisph's fluid lattice, with its
Tait stiffness matched to taisph's c0 and its dt fixed at taisph's (``splash_scene``): its own
defaults (stiffness 50 Pa, a CFL step) compress this water (by 77 %, as issue 19 reports). Its
walls are a volume map, so the table's "fluid Mps/s" column counts fluid particle-steps for
every row.
"""
from __future__ import annotations

import argparse
import csv
import functools
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
VENV = HERE / ".venv"
SHIM = VENV / "mpishim"
ROOT = HERE.parent.parent

NOTES = {
    "taisph": "continuity density + delta-SPH, Tait EOS, Monaghan AV, Adami walls, velocity-Verlet "
              "(1 force evaluation per step), cubic spline, h = 1.13 dx",
    "lammps": "pair sph/rhosum (density summation every step) + sph/taitwater (Tait, Monaghan AV), "
              "Lucy kernel with cutoff = taisph's support (2.26 dx), walls by fix sph/stationary, "
              "Verlet list with skin 0.3 cutoff rebuilt every 5 steps",
    "pysph": "its dam_break_2d example: WCSPH scheme (Tait, continuity, AV), h = 1.3 dx, "
             "2 wall layers, its own integrator, --nnps sfc (the default 'll' crashes at dx 0.01; "
             "sfc died with SIGSEGV in a 500-step run here, so PySPH runs 90 steps: --pysph-steps)",
}
NOTES_3D = {
    "taisph": "as in 2-D: continuity density + delta-SPH, Tait EOS, Monaghan AV, Adami walls (3 "
              "layers), velocity-Verlet (1 force evaluation per step), cubic spline, h = 1.24 dx",
    "lammps": "as in 2-D (density summation, Tait, Monaghan AV, Lucy kernel, fix sph/stationary "
              "walls, 3 layers, fixed dt), cutoff = taisph's 3-D support (2.48 dx)",
    "pysph": "its dam_break_3d example (SPHERIC test 2: column 1.228 x 1 x 0.55, tank 3.22 x 1 x "
             "1 with an obstacle): WCSPH scheme (Tait, continuity on fluid and solids, AV, "
             "Hughes-Graham correction), Wendland quintic, h = 1.3 dx, 1 boundary layer, "
             "EPEC integrator (2 force evaluations per step, plus 1 before the first step inside "
             "its loop time), adaptive dt damped over the first 50 steps; particles = fluid + "
             "boundary + obstacle, all of which it evaluates",
    "splishsplash": "pysplishsplash 2.19 (pip), its WCSPH (Becker & Teschner 2007: Tait with "
                    "the stiffness set to taisph's rho0 c0^2 / 7, pressure clamped at 0), taisph's "
                    "fixed dt (no CFL), cubic spline of support 2 dx (its fixed 4 radii; taisph's "
                    "2.48 dx), standard viscosity 0.01, walls as a volume map (Bender 2019) 2 dx "
                    "from the fluid, no wall particles; same 101,306-particle fluid lattice, y up; "
                    "OpenMP threads",
    "SPH_Taichi": "not run: it is not on PyPI (nor Debian), and GitHub cannot be reached from "
                  "this machine; the issue's quiet-machine figure for it is 0.78 M particle-"
                  "steps/s in 3-D, not measured here",
}
DEFAULT_DX = {2: 0.01, 3: 1.0 / 37}  # taisph.bench.CASES
DEFAULT_STEPS = {2: 1000, 3: 40}
DEFAULT_PYSPH_DX = {2: None, 3: 0.0188}  # 3-D: 99,905 fluid particles in dam_break_3d
DEFAULT_PYSPH_NNPS = {2: "sfc", 3: "ll"}


# ----------------------------------------------------------------------------- environment
def ensure_env(skip_install: bool, splash: bool = False) -> None:
    py = VENV / "bin" / "python"
    if not py.exists():
        if skip_install:
            sys.exit(f"run_peers: {VENV} is missing; run without --skip-install once")
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
        subprocess.check_call([str(py), "-m", "pip", "install", "-q", "lammps", "pysph"])
    if splash and not (VENV / "bin" / "splash").exists():
        if skip_install:
            sys.exit(f"run_peers: pysplishsplash is missing from {VENV}; run without --skip-install")
        subprocess.check_call([str(py), "-m", "pip", "install", "-q", "pysplishsplash"])
    if splash and find_gl_dispatch() is None:
        if os.geteuid() == 0 and not skip_install:
            subprocess.check_call(["apt-get", "install", "-y", "-q", "libglvnd0"],
                                  stdout=subprocess.DEVNULL)
        if find_gl_dispatch() is None:  # (run_splash preloads what this finds)
            sys.exit("run_peers: libGLdispatch.so.0 is missing under /usr/lib: "
                     "apt-get install libglvnd0")
    if shutil.which("mpirun") is None or not Path("/usr/lib/x86_64-linux-gnu/libmpich.so.12").exists():
        if os.geteuid() == 0 and not skip_install:
            subprocess.check_call(["apt-get", "install", "-y", "-q", "mpich"],
                                  stdout=subprocess.DEVNULL)
        else:
            sys.exit("run_peers: MPICH is missing: apt-get install mpich (it provides libmpich.so.12 "
                     "and mpirun)")
    SHIM.mkdir(exist_ok=True)
    link = SHIM / "libmpi.so.12"
    if not link.exists():
        candidates = sorted(Path("/usr/lib").glob("**/libmpich.so.12"))
        if not candidates:
            sys.exit("run_peers: libmpich.so.12 not found (apt-get install mpich)")
        link.symlink_to(candidates[0])


def peer_env() -> dict:
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = f"{SHIM}:{env.get('LD_LIBRARY_PATH', '')}"
    env["PATH"] = f"{VENV / 'bin'}:{env['PATH']}"
    env.pop("PYTHONPATH", None)
    return env


def run_timed(cmd, env=None, cwd=None) -> tuple[str, float, float]:
    """Run cmd; return (stdout+stderr, wall seconds, peak RSS in MiB of its largest process,
    descendants such as MPI ranks included: wait4's rusage covers the waited-for tree)."""
    import threading

    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, cwd=cwd,
                            text=True)
    chunks = []
    reader = threading.Thread(target=lambda: chunks.append(proc.stdout.read()))
    reader.start()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    reader.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    out = "".join(chunks)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{out[-3000:]}")
    return out, wall, usage.ru_maxrss / 1024.0


# ----------------------------------------------------------------------------- taisph
TAISPH_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
import taisph
dx, steps, prec = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
dim = int(sys.argv[4]) if len(sys.argv) > 4 else 2
scene = taisph.scenes.dam_break(dim=dim, dx=dx)
from taisph.parallel import launched_size
if launched_size() > 1:  # under mpiexec: slabs, one thread per rank
    from taisph.parallel import DistributedSimulation
    sim = DistributedSimulation(scene, precision=prec)
else:
    sim = taisph.Simulation(scene, precision=prec)
sim.step()
startup = time.perf_counter() - t0
t1 = time.perf_counter()
sim.run(steps=steps - 1)
loop = time.perf_counter() - t1
if hasattr(sim, "comm"):
    loop = sim.comm.allreduce(loop, op=__import__("mpi4py.MPI", fromlist=["MAX"]).MAX)
    if not sim.is_root:
        sys.exit(0)
print("RESULT " + json.dumps(dict(particles=sim.n, fluid=sim.n_fluid, steps=steps, loop=loop,
                                  startup=startup, dt=sim.dt)))
"""


def run_taisph(dx, steps, precision, dim=2, ranks=1, threads=None):
    """taisph in a fresh process: all cores as Taichi threads (ranks=1), ``threads`` threads, or
    ``ranks`` MPI ranks of one thread each (mpiexec of the mpich wheel; the slowest rank's loop
    time counts)."""
    cmd = [sys.executable, "-c", TAISPH_SCRIPT, str(dx), str(steps), precision, str(dim)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for k in [k for k in env if k.startswith(("PMI", "OMPI", "TAISPH_THREADS"))]:
        del env[k]
    if threads is not None:
        env["TAISPH_THREADS"] = str(threads)
    if ranks > 1:
        launcher = Path(sys.executable).parent / "mpiexec"
        cmd = [str(launcher) if launcher.exists() else "mpiexec", "-n", str(ranks)] + cmd
        env["TAISPH_THREADS"] = "1"
    out, wall, rss = run_timed(cmd, env=env, cwd=ROOT)
    res = json.loads(out.split("RESULT ", 1)[1].splitlines()[0])
    # the loop ran steps-1 steps; scale to a per-step rate
    rate = res["particles"] * (steps - 1) / res["loop"]
    code = f"taisph {precision}" + (f" {ranks} ranks" if ranks > 1 else "") + (
        f" {threads} thread" + ("s" if threads > 1 else "") if threads is not None else "")
    return dict(code=code, particles=res["particles"], steps=steps,
                loop_seconds=res["loop"] * steps / (steps - 1), total_seconds=wall,
                rate=rate, rate_total=res["particles"] * steps / wall, peak_rss_mib=rss,
                dt=res["dt"], fluid=res["fluid"])


# ----------------------------------------------------------------------------- LAMMPS
def _lammps_physics(rho0, c0, g, cut, dt, steps, ranks, down, extra) -> str:
    """What the 2-D and 3-D inputs share after the geometry: density summation + Tait pairs,
    gravity along ``down``, fix sph and stationary walls, the neighbour list, and slabs along
    x balanced on more than one rank."""
    bal = ""
    if ranks > 1:
        bal = ("balance 1.0 shift x 20 1.0\n"
               "fix bal all balance 200 1.05 shift x 20 1.05\n")
    return f"""set group all sph/rho {rho0}
group water type 1
group bc type 2
pair_style hybrid/overlay sph/rhosum 1 sph/taitwater
pair_coeff * * sph/taitwater {rho0} {c0} 0.1 {cut}
pair_coeff 1 1 sph/rhosum {cut}
fix grav water gravity {g} vector {down}
{extra}fix integrate water sph
fix walls bc sph/stationary
neighbor {0.3 * cut} bin
neigh_modify every 5 delay 0 check no
timestep {dt}
{bal}thermo {max(steps // 4, 1)}
run {steps}
"""


def lammps_input(dx, steps, dt, ranks, dim=2) -> str:
    if dim == 3:
        return lammps_input_3d(dx, steps, dt, ranks)
    rho0, g, H = 1000.0, 9.81, 2.0
    c0 = 10.0 * (2 * g * H) ** 0.5
    cut = 2.0 * 2.0 * dx / 3.141592653589793 ** 0.5  # taisph's support 2 h, h = 2 rad (2-D)
    t = 3 * dx  # three wall layers, as in taisph
    L, top = 4.0, 3.0
    return f"""
units lj
atom_style sph
dimension 2
boundary f f p
newton on
processors * 1 1
region box block {-t - dx} {L + t + dx} {-t - dx} {2 * top} -0.5 0.5 units box
create_box 2 box
lattice sq {1.0 / dx ** 2} origin 0.5 0.5 0.0
region water block 0 1.0 0 {H} -0.5 0.5 units box
region wl block {-t} 0 {-t} {top} -0.5 0.5 units box
region wr block {L} {L + t} {-t} {top} -0.5 0.5 units box
region wb block 0 {L} {-t} 0 -0.5 0.5 units box
region walls union 3 wl wr wb
create_atoms 1 region water
create_atoms 2 region walls
mass * {rho0 * dx * dx}
""" + _lammps_physics(rho0, c0, g, cut, dt, steps, ranks, "0 -1 0", "fix e2d all enforce2d\n")


def lammps_input_3d(dx, steps, dt, ranks) -> str:
    """The 3-D dam break of ``taisph.scenes.dam_break(dim=3)``: a column 1 x 1 x 2 in a tank
    4 x 1 (3 wall layers on the sides and the bottom, open top), the same physics as the 2-D
    input (density summation, Tait, fixed dt)."""
    rho0, g, H, a = 1000.0, 9.81, 2.0, 1.0
    c0 = 10.0 * (2 * g * H) ** 0.5
    cut = 4.0 * dx * (3.0 / (4.0 * 3.141592653589793)) ** (1.0 / 3.0)  # taisph's 2 h, h = 2 rad (3-D)
    t = 3 * dx
    L, top = 4.0, 3.0
    return f"""
units lj
atom_style sph
dimension 3
boundary f f f
newton on
processors * 1 1
region box block {-t - dx} {L + t + dx} {-t - dx} {a + t + dx} {-t - dx} {2 * top} units box
create_box 2 box
lattice sc {1.0 / dx ** 3} origin 0.5 0.5 0.5
region water block 0 {a} 0 {a} 0 {H} units box
region wxl block {-t} 0 {-t} {a + t} {-t} {top} units box
region wxr block {L} {L + t} {-t} {a + t} {-t} {top} units box
region wyl block 0 {L} {-t} 0 {-t} {top} units box
region wyr block 0 {L} {a} {a + t} {-t} {top} units box
region wb block 0 {L} 0 {a} {-t} 0 units box
region walls union 5 wxl wxr wyl wyr wb
create_atoms 1 region water
create_atoms 2 region walls
mass * {rho0 * dx ** 3}
""" + _lammps_physics(rho0, c0, g, cut, dt, steps, ranks, "0 0 -1", "")


LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run_lammps(dx, steps, dt, ranks, dim=2):
    with tempfile.TemporaryDirectory() as d:
        inp = Path(d) / "in.dambreak"
        inp.write_text(lammps_input(dx, steps, dt, ranks, dim))
        lmp = str(VENV / "bin" / "lmp")
        cmd = [lmp, "-in", str(inp), "-log", "none"]
        if ranks > 1:
            cmd = ["mpirun", "-np", str(ranks)] + cmd
        out, wall, rss = run_timed(cmd, env=peer_env(), cwd=d)
    m = LOOP_RE.search(out)
    if not m:
        raise RuntimeError("LAMMPS printed no loop time:\n" + out[-2000:])
    loop, procs, nsteps, atoms = float(m[1]), int(m[2]), int(m[3]), int(m[4])
    row = dict(code=f"LAMMPS {procs} rank{'s' if procs > 1 else ''}", particles=atoms, steps=nsteps,
               loop_seconds=loop, total_seconds=wall, rate=atoms * nsteps / loop,
               rate_total=atoms * nsteps / wall, peak_rss_mib=rss, dt=dt)
    water = re.search(r"Created (\d+) atoms", out)  # the first create_atoms is the water
    if dim == 3 and water:
        row["fluid"] = int(water[1])
    return row


# ----------------------------------------------------------------------------- PySPH
def run_pysph(dx, steps, openmp, dim=2, nnps=None):
    """PySPH's ``dam_break_2d`` / ``dam_break_3d`` example for exactly ``steps`` steps
    (``--max-steps``; the 3-D example's step is adaptive, so ``--tf`` would not fix the count).

    NNPS (default DEFAULT_PYSPH_NNPS): in 2-D PySPH 1.0b2's default linked-list NNPS dies with
    SIGSEGV after a few steps at dx ~ 0.01 on this machine (dx = 0.03 runs), so 2-D uses its
    space-filling-curve NNPS; in 3-D the default ran at dx = 0.0188 (40 steps, serial and
    OpenMP), so the 3-D rows keep it."""
    nnps = nnps or DEFAULT_PYSPH_NNPS[dim]
    h = 1.3 * dx
    if dim == 2:
        c0 = 10.0 * (2 * 9.81 * 2.0) ** 0.5
        dt = 0.125 * h / c0  # the example's own fixed step for the WCSPH scheme
    else:
        c0 = 10.0 * (2 * 9.81 * 0.55) ** 0.5  # 10 x the example's maximum speed
        dt = 0.25 * h / (1.1 * c0)  # the example's starting step (adaptive, damped over 50 steps)
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(VENV / "bin" / "pysph"), "run", f"dam_break_{dim}d", "--dx", str(dx),
               "--max-steps", str(steps), "--disable-output", "-d", str(Path(d) / "out"),
               "--openmp" if openmp else "--no-openmp", "--nnps", nnps]
        out, wall, rss = run_timed(cmd, env=peer_env(), cwd=d)
        prof = Path(d) / "out" / "profile_info.csv"
        nsteps = None
        if prof.exists():
            for row in csv.DictReader(prof.open()):
                if row["function"] == "Solver._get_timestep":
                    nsteps = int(row["calls"]) - 1  # once before the loop, then once per step
    total = int(re.search(r"Total: (\d+)", out)[1])
    fluid = re.search(r"fluid: (\d+)", out)
    loop = float(re.search(r"Run took: ([0-9.eE+-]+) secs", out)[1])
    nsteps = nsteps or steps
    row = dict(code=f"PySPH {'OpenMP' if openmp else 'serial'}", particles=total, steps=nsteps,
               loop_seconds=loop, total_seconds=wall, rate=total * nsteps / loop,
               rate_total=total * nsteps / wall, peak_rss_mib=rss, dt=dt)
    if dim == 3 and fluid:
        row["fluid"] = int(fluid[1])
    return row


# ----------------------------------------------------------------------------- SPlisHSPlasH
SPLASH_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
import pysplishsplash as sph
scene, steps, outdir = sys.argv[1], int(sys.argv[2]), sys.argv[3]
base = sph.Exec.SimulatorBase()
base.init(sceneFile=scene, useGui=False, outputDir=outdir, initialPause=False, useCache=False)
marks, count = {}, [0]
def after_step():  # the loop time runs from the end of step 1 to the end of step `steps`
    count[0] += 1
    if count[0] == 1:
        marks["t1"] = time.perf_counter()
    if count[0] == steps:
        marks["t2"] = time.perf_counter()
        base.setValueFloat(base.STOP_AT, 1.0e-30)  # the next call returns without a step
base.setTimeStepCB(after_step)
base.initSimulation()
base.runSimulation()
fm = sph.Simulation.getCurrent().getFluidModel(0)
n, rho0 = fm.numActiveParticles(), fm.getDensity0()
rho = [fm.getDensity(i) / rho0 for i in range(n)]
print("RESULT " + json.dumps(dict(fluid=n, steps=count[0], loop=marks["t2"] - marks["t1"],
      startup=marks["t1"] - t0, dt=sph.TimeManager.getCurrent().getTimeStepSize(),
      rho_mean=sum(rho) / n, rho_max=max(rho))), flush=True)
base.cleanup()
"""
SPLASH_GAP = 2.0  # wall to the nearest fluid particle's centre, in dx (volume maps need 1.5-2)


def splash_scene(dx: float, dt: float, c0: float, rho0: float, gamma: float) -> dict:
    """SPlisHSPlasH's WCSPH (Becker & Teschner 2007) on taisph's 3-D dam-break lattice: the same
    101,306 fluid particles (a column 1 x 1 x 2 of spacing dx, y up), its Tait stiffness set to
    taisph's B = rho0 c0^2 / gamma, a fixed dt (no CFL), the tank 4 x 1 as a volume map (Bender
    2019) SPLASH_GAP dx from the fluid, its standard viscosity 0.01, cubic spline of support 2 dx
    (its fixed 4 particle radii)."""
    L, W, H, top = 4.0, 1.0, 2.0, 3.0
    off = (SPLASH_GAP - 0.5) * dx  # taisph's walls sit 0.5 dx from the first particle
    lo, hi = [-off, -off, -off], [L + off, top, W + off]
    size = [b - a for a, b in zip(lo, hi)]
    n = [round(1.0 / dx), round(H / dx), round(W / dx)]
    return {
        "Configuration": {
            "particleRadius": dx / 2, "simulationMethod": 0, "gravitation": [0, -9.81, 0],
            "timeStepSize": dt, "cflMethod": 0, "boundaryHandlingMethod": 2, "stopAt": 1.0e9,
            "WCSPH": {"stiffness": rho0 * c0 ** 2 / gamma, "exponent": gamma},
        },
        "Materials": [{"id": "Fluid", "density0": rho0, "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": 0.01}}],
        "RigidBodies": [{
            "geometryFile": str(splash_data() / "models" / "UnitBox.obj"),
            "translation": [(a + b) / 2 for a, b in zip(lo, hi)], "scale": size,
            "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
            "mapResolution": [int(10 * s) + 1 for s in size]}],
        # mode 0 puts particles from start + dx to end - dx: k particles need k + 1 spacings
        "FluidBlocks": [{"denseMode": 0, "start": [-0.5 * dx] * 3,
                         "end": [(k + 0.5) * dx for k in n]}],
    }


def splash_data() -> Path:
    return VENV / "bin" / "data"


def find_gl_dispatch() -> str | None:
    """pysplishsplash links libGLdispatch.so.0 (its GUI) even headless; it must be preloaded."""
    found = sorted(Path("/usr/lib").glob("**/libGLdispatch.so.0"))
    return str(found[0]) if found else None


@functools.lru_cache(maxsize=None)
def taisph_time_step(dx: float) -> dict:
    """taisph's own dt and EOS constants for its 3-D dam break (host-side, no compile)."""
    sys.path.insert(0, str(ROOT))
    import taisph
    from taisph.preflight import time_step_limits

    scene = taisph.scenes.dam_break(dim=3, dx=dx)
    return dict(dt=min(time_step_limits(scene).values()), c0=scene.c0, rho0=scene.rho0,
                gamma=scene.gamma)


def run_splash(dx, steps, threads):
    """SPlisHSPlasH's WCSPH on ``threads`` OpenMP threads for exactly ``steps`` steps at taisph's
    dt. Its rate counts fluid particle-steps: it has no wall particles."""
    c = taisph_time_step(dx)
    with tempfile.TemporaryDirectory() as d:
        scene = Path(d) / "dam_break_3d.json"
        scene.write_text(json.dumps(splash_scene(dx, **c)))
        env = dict(peer_env(), OMP_NUM_THREADS=str(threads), LD_PRELOAD=find_gl_dispatch())
        out, wall, rss = run_timed([str(VENV / "bin" / "python"), "-c", SPLASH_SCRIPT, str(scene),
                                    str(steps), str(Path(d) / "out")], env=env, cwd=d)
    if "RESULT " not in out:
        raise RuntimeError("SPlisHSPlasH printed no result:\n" + out[-2000:])
    res = json.loads(out.split("RESULT ", 1)[1].splitlines()[0])
    if res["rho_max"] > 1.05:  # taisph's c0 keeps the water within about 1 %
        raise RuntimeError(f"SPlisHSPlasH compressed the water: max rho / rho0 {res['rho_max']:.3f}")
    n, done = res["fluid"], res["steps"]
    return dict(code=f"SPlisHSPlasH {threads} thread" + ("s" if threads > 1 else ""), particles=n,
                fluid=n, steps=done, loop_seconds=res["loop"] * done / (done - 1),
                total_seconds=wall, rate=n * (done - 1) / res["loop"],
                rate_total=n * done / wall, peak_rss_mib=rss, dt=res["dt"])


# ----------------------------------------------------------------------------- driver
def median_row(rows):
    keys = ["loop_seconds", "total_seconds", "rate", "rate_total", "peak_rss_mib"]
    out = dict(rows[0])
    for k in keys:
        out[k] = statistics.median(r[k] for r in rows)
    return out


def main(argv=None):
    global VENV, SHIM
    load0 = os.getloadavg()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3],
                    help="2: the 2-D dam break (default); 3: the 3-D row set")
    ap.add_argument("--steps", type=int, default=None, help="default 1000 (2-D), 40 (3-D)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dx", type=float, default=None, help="default 0.01 (2-D), 1/37 (3-D)")
    ap.add_argument("--ranks", type=int, default=os.cpu_count())
    ap.add_argument("--pysph-dx", type=float, default=None,
                    help="PySPH's spacing (default: dx in 2-D, 0.0188 in 3-D)")
    ap.add_argument("--pysph-nnps", default=None, help="PySPH's NNPS (default: sfc in 2-D, ll in 3-D)")
    ap.add_argument("--pysph-steps", type=int, default=None,
                    help="PySPH's steps: default 90 in 2-D (its sfc NNPS died with SIGSEGV "
                         "before 500 steps at dx 0.01 here), --steps in 3-D; rates are per step")
    ap.add_argument("--only", nargs="+", default=["taisph", "lammps", "pysph", "splishsplash"],
                    choices=["taisph", "lammps", "pysph", "splishsplash"],
                    help="which codes (splishsplash: 3-D only)")
    ap.add_argument("--skip-install", action="store_true")
    ap.add_argument("--peers-venv", default=None,
                    help=f"the peers' virtual environment (default {VENV}; e.g. a git worktree "
                         "can point at the main checkout's)")
    ap.add_argument("--out", default=None,
                    help=f"CSV to write (default {HERE / 'results.csv'}; 3-D: results_3d.csv)")
    args = ap.parse_args(argv)
    dim = args.dim
    if args.steps is None:
        args.steps = DEFAULT_STEPS[dim]
    if args.dx is None:
        args.dx = DEFAULT_DX[dim]
    if args.out is None:
        args.out = str(HERE / ("results.csv" if dim == 2 else "results_3d.csv"))
    if args.peers_venv:
        VENV = Path(args.peers_venv).resolve()
        SHIM = VENV / "mpishim"
    if {"lammps", "pysph", "splishsplash"} & set(args.only):
        ensure_env(args.skip_install, splash=dim == 3 and "splishsplash" in args.only)
    jobs = []
    if "taisph" in args.only:
        jobs += [("taisph f32", lambda: run_taisph(args.dx, args.steps, "f32", dim)),
                 ("taisph f64", lambda: run_taisph(args.dx, args.steps, "f64", dim)),
                 # one core against LAMMPS on 1 rank (loops compiled serial: runtime.serial_loops)
                 ("taisph f32 1 thread", lambda: run_taisph(args.dx, args.steps, "f32", dim,
                                                              threads=1))]
        if args.ranks > 1:  # the same code on MPI ranks (taisph.parallel), as LAMMPS runs
            jobs += [(f"taisph f32 {args.ranks} ranks",
                      lambda: run_taisph(args.dx, args.steps, "f32", dim, args.ranks)),
                     (f"taisph f64 {args.ranks} ranks",
                      lambda: run_taisph(args.dx, args.steps, "f64", dim, args.ranks))]
    if dim == 2:
        dt = 0.25 * 2.0 * args.dx / 3.141592653589793 ** 0.5 / (10.0 * (2 * 9.81 * 2.0) ** 0.5)
    else:  # 0.25 h / c0, h = 2 rad, as benchmarks/mpi/bench_mpi.py gives LAMMPS
        rad = args.dx * (3.0 / (4.0 * 3.141592653589793)) ** (1.0 / 3.0)
        dt = 0.25 * 2.0 * rad / (10.0 * (2 * 9.81 * 2.0) ** 0.5)
    if "lammps" in args.only:
        jobs += [("LAMMPS 1", lambda: run_lammps(args.dx, args.steps, dt, 1, dim))]
        if args.ranks > 1:
            jobs += [(f"LAMMPS {args.ranks}",
                      lambda: run_lammps(args.dx, args.steps, dt, args.ranks, dim))]
    pdx = args.pysph_dx or DEFAULT_PYSPH_DX[dim] or args.dx
    nnps = args.pysph_nnps or DEFAULT_PYSPH_NNPS[dim]
    if "pysph" in args.only:
        # warm PySPH's compile cache once (its first run compiles Cython for minutes)
        run_pysph(pdx, 2, False, dim, nnps)
        run_pysph(pdx, 2, True, dim, nnps)
        psteps = args.pysph_steps or (min(args.steps, 90) if dim == 2 else args.steps)
        jobs += [("PySPH serial", lambda: run_pysph(pdx, psteps, False, dim, nnps)),
                 ("PySPH OpenMP", lambda: run_pysph(pdx, psteps, True, dim, nnps))]
    if "splishsplash" in args.only and dim == 3:
        jobs += [("SPlisHSPlasH 1", lambda: run_splash(args.dx, args.steps, 1))]
        if args.ranks > 1:
            jobs += [(f"SPlisHSPlasH {args.ranks}",
                      lambda: run_splash(args.dx, args.steps, args.ranks))]
    results = {name: [] for name, _ in jobs}
    failed = {}
    # interleave the repeats so a burst of load on the shared machine hits every code alike
    for _ in range(args.repeat):
        for name, job in jobs:
            if name in failed:
                continue
            try:
                results[name].append(job())
            except RuntimeError as exc:  # a peer that crashes is reported, not fatal
                failed[name] = str(exc).splitlines()[0]
                print(f"  {name}: FAILED {failed[name]}", flush=True)
                continue
            print(f"  {name}: {results[name][-1]['rate'] / 1e6:.2f} M particle-steps/s", flush=True)
    rows = [median_row(results[name]) for name, _ in jobs if results[name]]
    base = next((r for r in rows if r["code"] == "taisph f32"), rows[0])
    for r in rows:
        r["ratio_to_taisph_f32"] = r["rate"] / base["rate"]
        r["ratio_total_to_taisph_f32"] = r["rate_total"] / base["rate_total"]
        if "fluid" in r:  # fluid particle-steps/s: SPlisHSPlasH has no wall particles
            r["fluid_rate"] = r["rate"] * r["fluid"] / r["particles"]
    cols = ["code", "particles", "steps", "loop_seconds", "total_seconds", "rate", "rate_total",
            "peak_rss_mib", "ratio_to_taisph_f32", "ratio_total_to_taisph_f32"]
    if dim == 3:
        cols += ["fluid", "fluid_rate"]
    if dim == 2:
        print(f"\n2-D dam break, dx={args.dx}, {args.steps} steps, median of {args.repeat}, "
              f"{os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}")
    else:
        print(f"\n3-D dam break, dx={args.dx:.6g} (PySPH dam_break_3d: dx={pdx}, nnps {nnps}), "
              f"{args.steps} steps for every code, median of {args.repeat}, {os.cpu_count()} cores, "
              f"load average {load0[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end, "
              f"{time.strftime('%Y-%m-%d %H:%M')}")
    print(f"{'code':<20}{'particles':>10}{'steps':>7}{'loop s':>9}{'total s':>9}"
          f"{'Mps/s':>8}{'Mps/s*':>8}{'RSS MiB':>9}{'ratio':>7}{'ratio*':>8}"
          + (f"{'fluid Mps/s':>12}" if dim == 3 else ""))
    for r in rows:
        fluid = ""
        if dim == 3:
            fluid = f"{r['fluid_rate'] / 1e6:>12.2f}" if "fluid_rate" in r else f"{'':>12}"
        print(f"{r['code']:<20}{r['particles']:>10}{r['steps']:>7}{r['loop_seconds']:>9.2f}"
              f"{r['total_seconds']:>9.2f}{r['rate'] / 1e6:>8.2f}{r['rate_total'] / 1e6:>8.2f}"
              f"{r['peak_rss_mib']:>9.0f}{r['ratio_to_taisph_f32']:>7.2f}"
              f"{r['ratio_total_to_taisph_f32']:>8.2f}" + fluid)
    print("(Mps/s: million particle-steps per second of the stepping loop; *: start-up and "
          "compilation included)")
    if dim == 3:
        fl = [f"{r['code']} {r['fluid']:,} of {r['particles']:,}" for r in rows if "fluid" in r]
        print("Particles are all particles, walls included (SPlisHSPlasH: fluid only, its walls "
              "are a volume map); the fluid share: " + "; ".join(fl)
              + "; fluid Mps/s counts fluid particle-steps only")
    for k, v in (NOTES if dim == 2 else NOTES_3D).items():
        print(f"  {k}: {v}")
    for name, why in failed.items():
        print(f"  FAILED {name}: {why}")
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols + ["dt"], extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
