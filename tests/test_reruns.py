"""Cheap reruns (issue 16): the scalar parameters that need no new code are runtime values, so
``Simulation.reset`` reuses every compiled kernel and equals a new Simulation bit for bit."""
import time

import numpy as np
import pytest
from taichi.lang import kernel_impl

import taisph
from conftest import periodic_box


class CompileCounter:
    """Counts the Taichi kernels compiled (a materialisation of a key not yet compiled)."""

    def __init__(self, monkeypatch):
        self.count = 0
        orig = kernel_impl.Kernel.materialize

        def counting(kernel, key=None, args=None, arg_features=None):
            k = (kernel.func, 0, kernel.autodiff_mode) if key is None else key
            if k not in kernel.compiled_kernels:
                self.count += 1
            return orig(kernel, key, args, arg_features)

        monkeypatch.setattr(kernel_impl.Kernel, "materialize", counting)


def same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def run(sim, steps=6):
    sim.run(steps=steps)
    return sim.snapshot()


def test_reset_with_other_constants_equals_a_new_simulation_and_compiles_nothing(monkeypatch):
    scene = taisph.scenes.dam_break(dx=0.1)
    counter = CompileCounter(monkeypatch)
    t0 = time.perf_counter()
    sim = taisph.Simulation(scene, precision="f32", preflight=False)
    first = run(sim)
    new_seconds = time.perf_counter() - t0
    compiled_new = counter.count
    assert compiled_new > 5
    change = dict(av_alpha=0.3, av_beta=0.1, c0=1.3 * scene.c0, rho0=0.9 * scene.rho0,
                  gravity=(0.5, -7.0), cfl=0.2)
    t0 = time.perf_counter()
    sim.reset(**change)
    again = run(sim)
    reset_seconds = time.perf_counter() - t0
    assert counter.count == compiled_new, "reset compiled kernels"
    print(f"new Simulation + 6 steps {new_seconds:.2f} s ({compiled_new} kernels compiled); "
          f"reset + 6 steps {reset_seconds:.3f} s (none)")
    assert not np.array_equal(first["x"], again["x"])  # the constants took effect
    fresh = taisph.Simulation(scene.replace(**change), precision="f32", preflight=False)
    same(run(fresh), again)
    # and back: the first run again, bit for bit
    sim.reset(scene)
    same(run(sim), first)
    assert sim.t == first["t"] and sim.step_count == 6
    fresh.close()
    # what needs new code is refused, naming what differs
    with pytest.raises(taisph.TaisphError, match=r"particles: \d+ -> \d+.*new taisph.Simulation"):
        sim.reset(taisph.scenes.dam_break(dx=0.08))
    with pytest.raises(taisph.TaisphError, match=r"viscous \(nu > 0\): False -> True"):
        sim.reset(nu=1e-3)
    with pytest.raises(taisph.TaisphError, match="parameter"):
        sim.reset(no_such_parameter=1.0)
    sim.reset(av_alpha=0.2)  # still usable after a refusal
    assert sim.step_count == 0 and sim.scene.av_alpha == 0.2
    sim.close()
    with pytest.raises(taisph.TaisphError, match="closed"):
        sim.reset()
    with pytest.raises(taisph.TaisphError, match="closed"):
        sim.step()
    # a new Simulation of an equal-shaped scene takes the closed one's compiled parts
    before = counter.count
    pooled = taisph.Simulation(scene.replace(**change), precision="f32", preflight=False)
    same(run(pooled), again)
    assert counter.count == before
    pooled.close()


def test_reset_of_an_energy_box_with_viscosity_and_delta(monkeypatch):
    """Ideal gas (its gamma at run time), laminar and artificial viscosity, a continuity
    density with delta-SPH and gravity: the reset equals a new Simulation bit for bit."""
    for kw, change in [
        (dict(energy=True, eos="ideal_gas", nu=0.01, av_alpha=1.0, density="continuity",
              delta=0.1, jitter=0.02, gravity=(0.0, -1.0)),
         dict(nu=0.03, gamma=1.6, av_alpha=0.5, background_pressure=0.1, delta=0.05,
              gravity=(0.3, -2.0))),
    ]:
        jitter = kw.pop("jitter")
        scene = periodic_box(2, 10, jitter=jitter, **kw)
        if kw.get("energy"):
            for part in scene._parts:
                part["e"] = np.full(len(part["x"]), 1.0)
        sim = taisph.Simulation(scene, preflight=False)
        run(sim)  # the same steps as after the reset: every kernel they need is compiled
        counter = CompileCounter(monkeypatch)
        sim.reset(**change)
        assert counter.count == 0  # (the run after may take a path the first did not)
        got = run(sim)
        fresh = taisph.Simulation(scene.replace(**change), preflight=False)
        same(run(fresh), got)
        sim.close()
        fresh.close()




def test_close_returns_the_memory_of_simulations():
    """RSS stays flat over 20 Simulations of equal-shaped scenes (other av_alpha) made, run
    and closed in one process: the second and later reuse the first one's compiled parts
    (issue 16 measured 9-14 MB more per Simulation before). Measured here: see the comment."""
    import json
    import subprocess
    import sys

    code = (
        "import json, taisph\n"
        "def rss():\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith('VmRSS'): return int(line.split()[1]) / 1024\n"
        "scene = taisph.scenes.dam_break(dx=0.1)\n"
        "out = []\n"
        "for i in range(20):\n"
        "    sim = taisph.Simulation(scene.replace(av_alpha=0.01 * (i + 1)), preflight=False)\n"
        "    sim.run(steps=3)\n"
        "    sim.close()\n"
        "    out.append(rss())\n"
        "print(json.dumps(out))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    rss = json.loads(p.stdout.strip().splitlines()[-1])
    print("RSS MB after each close:", [round(r, 1) for r in rss])
    # growth from the 2nd to the 20th Simulation; measured (TAISPH_THREADS=1, x64): 127.9 MB
    # after every close, 0.0 MB per Simulation (before the pool: 9-14 MB each, issue 16)
    grow = (rss[-1] - rss[1]) / (len(rss) - 2)
    assert grow < 0.5, f"RSS grows {grow:.2f} MB per Simulation: {rss}"


def test_constants_are_read_once_a_row_from_the_field_and_forgotten_after(monkeypatch):
    """physics/constants.py: between load_constants and forget_constants ``const`` returns the
    values read at load (one read a particle, not one a pair), in nested loops and branches
    too, after it the field again; the step's kernels take that path, every loop forgets what
    it loaded, and a note left by a compilation that raised does not outlive it."""
    import taichi as ti

    from taisph import runtime
    from taisph.physics import constants

    hits = []
    loaded = constants._loaded
    monkeypatch.setattr(constants, "_loaded", lambda field: hits.append(1) or loaded(field))
    # a size of its own: its kernels compile here (the Python front end runs even when
    # Taichi's offline cache then finds the machine code)
    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.0975), precision="f64",
                            preflight=False)
    sim.run(steps=4)  # a separate step (lists built) and fused ones
    assert len(hits) > 20, "the step's pair terms did not read the loaded constants"
    assert constants._LOADED == {}

    @ti.data_oriented
    class Holder(constants.RuntimeConstants):
        pass

    runtime.ensure("cpu", "f64")
    h = Holder()
    h.rt = ti.field(ti.f64, len(constants.NAMES))
    out = ti.field(ti.f64, 4)
    c0 = constants.INDEX["c0"]

    def make_probe():
        @ti.kernel
        def probe():
            for _ in range(1):
                h.load_constants()
                h.rt[c0] = 7.0  # the field changes; the loaded vector does not
                out[0] = h.const("c0")
                for j in range(3):
                    if j == 2:
                        out[3] = h.const("c0") * j
                h.forget_constants()
                out[1] = h.const("c0")
            out[2] = h.const("c0")
        return probe

    h.rt[c0] = 3.0
    make_probe()()
    assert out.to_numpy().tolist() == [3.0, 7.0, 7.0, 6.0]
    assert constants._LOADED == {}

    @ti.kernel
    def fails():
        for _ in range(1):
            h.load_constants()
            out[0] = h.const("no_such_constant")
            h.forget_constants()

    with pytest.raises(Exception, match="no_such_constant"):
        fails()
    assert constants._LOADED != {}  # the compilation raised between load and forget

    @ti.kernel
    def plain():
        out[0] = h.const("c0")  # no load here: the field, not the failed kernel's vector

    h.rt[c0] = 5.0
    plain()
    assert out[0] == 5.0
    runtime.ensure("cpu", "f64")  # what a new Simulation calls first drops the note
    assert constants._LOADED == {}
    make_probe()()
    assert out.to_numpy().tolist() == [5.0, 7.0, 7.0, 10.0]
    assert constants._LOADED == {}
    sim.close()
