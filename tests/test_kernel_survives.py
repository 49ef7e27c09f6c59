"""A notebook kernel that never dies (issue 16): objects whose Taichi runtime was reset refuse
with a TaisphError instead of aborting the process; Ctrl-C (SIGINT) at any point of a build or
a run leaves the process usable and the run exact; close() gives the memory back.

Each check runs in a child process: the defects it guards against abort or wedge the process."""
import json
import os
import subprocess
import sys
import textwrap


ENV = {**os.environ, "TAISPH_THREADS": "1", "ENABLE_TAICHI_HEADER_PRINT": "False"}


def _child(code: str, timeout=300):
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, timeout=timeout, env=ENV)
    return out


def test_renderer_from_a_replaced_runtime_refuses_instead_of_aborting():
    """Reproduces the 'Kernel died' of issue 16: a Renderer kept from an f64 Simulation, used
    after an f32 one reset the runtime, aborted in struct_llvm.cpp (get_stub)."""
    out = _child("""
        import taisph
        from taisph.render import Renderer
        a = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), precision="f64")
        r = Renderer.for_simulation(a, size=(64, 48))
        r.render(0.0)
        b = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), precision="f32")
        for call in (lambda: r.render(0.0), r.to_numpy, lambda: a.run(steps=1),
                     lambda: Renderer.for_simulation(a)):
            try:
                call()
                print("NO ERROR")
            except taisph.TaisphError as exc:
                print("REFUSED:", exc)
        r.close(); a.close()  # closing dead objects is harmless
        r2 = Renderer.for_simulation(b, size=(64, 48))
        print("NEW OK", r2.frame(b.t).shape)
    """)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    refused = [ln for ln in lines if ln.startswith("REFUSED")]
    assert len(refused) == 4, out.stdout + out.stderr
    assert "Renderer.for_simulation" in refused[0] and "precision='f32'" in refused[0]
    assert "create it again" in refused[2]
    assert "NEW OK (48, 64, 3)" in lines


def test_an_open_fields_builder_does_not_break_the_next_simulation():
    """An interrupt that left a FieldsBuilder open (before taisph deferred it) made every later
    kernel raise 'Field builder ... is not finalized'; the next Simulation closes it."""
    out = _child("""
        import taichi as ti, taisph
        a = taisph.Simulation(taisph.scenes.dam_break(dx=0.1))
        fb = ti.FieldsBuilder()           # what an interrupt mid-build leaves behind
        fb.dense(ti.i, 10).place(ti.field(ti.f64))
        b = taisph.Simulation(taisph.scenes.dam_break(dx=0.1))
        b.run(steps=2)
        print("OK", b.step_count)
    """)
    assert out.returncode == 0 and "OK 2" in out.stdout, out.stdout + out.stderr


def test_sigint_at_random_points_keeps_the_process_and_the_run_exact():
    """SIGINT at random moments: during a Simulation's build, then many times during a run.
    A new Simulation then works, and the interrupted run, continued, equals an uninterrupted
    one bit for bit (the state never runs a step ahead of t/step)."""
    out = _child("""
        import json, os, random, signal, time
        import numpy as np, taisph
        scene = lambda: taisph.scenes.dam_break(dx=0.1)
        pid, rng, N = os.getpid(), random.Random(16), 80
        t0 = time.perf_counter()
        ref = taisph.Simulation(scene())
        init = time.perf_counter() - t0
        ref.run(steps=N)
        want = ref.snapshot()

        # a real SIGINT, sent from an alarm at a random moment (a timer thread would wait for
        # the GIL, ~5 ms, and miss the short steps)
        signal.signal(signal.SIGALRM, lambda *a: os.kill(pid, signal.SIGINT))
        # Ctrl-C's own handler, also where this process inherited SIGINT ignored (a suite started
        # in the background by a shell without job control: then no alarm interrupted anything)
        signal.signal(signal.SIGINT, signal.default_int_handler)

        class interrupt_after:
            def __init__(self, delay):
                try:
                    signal.setitimer(signal.ITIMER_REAL, max(delay, 1e-5))
                except KeyboardInterrupt:
                    pass  # it fired before setitimer returned: nothing of taisph's was running

            def join(self):
                try:
                    while signal.getitimer(signal.ITIMER_REAL)[0] > 0:
                        time.sleep(1e-4)
                except KeyboardInterrupt:
                    pass  # it fired after what it was meant to interrupt had returned

        built_hits = 0
        for _ in range(2):  # interrupted builds
            tm = interrupt_after(rng.uniform(0.0, init))
            try:
                s = taisph.Simulation(scene())
                tm.join(); time.sleep(0.01)
            except KeyboardInterrupt:
                built_hits += 1
            tm.join()
        sim = taisph.Simulation(scene())   # a new Simulation works
        sim.step()  # compiles
        t1 = time.perf_counter(); sim.run(steps=3); one = (time.perf_counter() - t1) / 3
        hits, consistent = 0, True
        while sim.step_count < N:
            tm = interrupt_after(rng.uniform(0.0, 3 * one))
            try:
                sim.run(steps=N - sim.step_count)
                tm.join(); time.sleep(0.002)
            except KeyboardInterrupt:
                hits += 1
                snap = sim.snapshot()
                # t is the sum of the dts of the steps taken: a state a step ahead would not match
                consistent &= snap["step"] == sim.step_count
            tm.join()
        got = sim.snapshot()
        same = all(np.array_equal(got[k], want[k]) for k in ("x", "v", "rho", "p"))
        print(json.dumps({"built_hits": built_hits, "hits": hits, "same": bool(same),
                          "t_same": bool(got["t"] == want["t"]), "consistent": bool(consistent)}))
    """)
    assert out.returncode == 0, out.stdout + out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    print(res)
    assert res["hits"] >= 5, res          # the run was really interrupted, many times
    assert res["same"] and res["t_same"] and res["consistent"], res
