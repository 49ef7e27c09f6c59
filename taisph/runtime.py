"""The one Taichi runtime of the process, started on demand (never at import).

Taichi holds a single runtime per process whose default float type is fixed at ``ti.init``.
Simulations that ask for the same arch and precision share it; one that asks for another resets
it, which invalidates the fields of earlier simulations (they then refuse to run with a clear
message instead of crashing inside Taichi).
"""
from __future__ import annotations

import contextlib
import os
import _signal
import signal
import threading
import warnings

import taichi as ti

from .errors import TaisphError, bad

ARCHES = ("cpu", "gpu")
PRECISIONS = ("f32", "f64")
CPU_ARCHES = ("x64", "arm64")
# backends with a 64-bit pow/exp (LLVM); Vulkan and OpenGL compile f64 + - x / sqrt only
NATIVE_POW = ("x64", "arm64", "cuda", "amdgpu")
GPU_BACKENDS = ("cuda", "vulkan", "opengl", "gles", "metal", "amdgpu", "dx11", "dx12")
# refused with one line: on Mesa's llvmpipe ti.init segfaults unless EGL_PLATFORM=surfaceless,
# f64 atomics abort and every run ended with a field-free assertion (issue 18)
REFUSED = ("opengl", "gles")

_current: dict = {"key": None, "generation": 0, "actual_arch": None, "serial": False}


def ensure(arch: str = "cpu", precision: str = "f64") -> int:
    """Start (or reuse) the Taichi runtime for ``arch`` and ``precision``; returns its generation."""
    if arch not in ARCHES:
        raise bad("arch", arch, "'cpu' or 'gpu'")
    if precision not in PRECISIONS:
        raise bad("precision", precision, "'f32' or 'f64'")
    key = (arch, precision)
    close_open_builders()
    from .physics.constants import forget_all

    forget_all()  # a note a failed compilation left (physics/constants.py) must not outlive it
    if _current["key"] == key:
        return _current["generation"]
    fp = ti.f32 if precision == "f32" else ti.f64
    # IEEE arithmetic by default: with fast-math LLVM re-associates the neighbour sums by row
    # length, so a run would depend on when its neighbour lists were rebuilt (measured:
    # tests/test_neighbors.py). TAISPH_FAST_MATH=1 trades that for about 7 % in the force pass.
    kwargs = dict(default_fp=fp, default_ip=ti.i32, offline_cache=True, log_level=ti.WARN,
                  fast_math=os.environ.get("TAISPH_FAST_MATH", "0") == "1")
    if os.environ.get("TAISPH_PROFILE"):
        kwargs["kernel_profiler"] = True  # ti.profiler.print_kernel_profiler_info() then works
    threads = env_threads()
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    require = os.environ.get("TAISPH_REQUIRE_GPU", "0") == "1"
    gpu = None
    if arch == "gpu":
        gpu, has_f64 = _probe_gpu()
        if gpu in REFUSED:
            raise TaisphError(
                f"arch='gpu': Taichi found only the {gpu} backend here, which taisph refuses "
                "(f64 atomics abort, runs end in an assertion); install a Vulkan driver "
                "(Debian: mesa-vulkan-drivers) or use arch='cpu'")
        if gpu is not None and precision == "f64" and not has_f64:
            raise TaisphError(f"precision='f64' is not allowed on this GPU ({gpu}: no 64-bit "
                              "floats); use precision='f32' or arch='cpu'")
        if gpu is None:
            if require:
                raise TaisphError("arch='gpu' with TAISPH_REQUIRE_GPU=1, but Taichi found no "
                                  "usable GPU backend (CUDA or Vulkan) here")
            warnings.warn("taisph: arch='gpu' asked for, but Taichi found no usable GPU backend "
                          "(CUDA, Vulkan or Metal); running on the CPU",
                          RuntimeWarning, stacklevel=3)
    if _current["key"] is not None:
        ti.reset()  # earlier simulations' fields die with it (their generation no longer matches)
        _current["key"], _current["actual_arch"] = None, None
        _current["generation"] += 1
    ti.init(arch=getattr(ti, gpu) if gpu else ti.cpu, **kwargs)
    got = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    if gpu is not None and got in CPU_ARCHES:  # Taichi's own silent fallback
        if require:
            ti.reset()
            _current["generation"] += 1
            raise TaisphError(f"arch='gpu' with TAISPH_REQUIRE_GPU=1: Taichi fell back from "
                              f"{gpu} to the CPU ({got})")
        warnings.warn(f"taisph: arch='gpu': Taichi could not start {gpu} and fell back to the "
                      f"CPU ({got})", RuntimeWarning, stacklevel=3)
    _current["key"] = key
    _current["generation"] += 1
    _current["actual_arch"] = got
    n_threads = int(threads) if threads else (os.cpu_count() or 1)
    _current["serial"] = _current["actual_arch"] in CPU_ARCHES and n_threads <= 1
    return _current["generation"]


def env_threads() -> int | None:
    """``TAISPH_THREADS`` (CPU threads of the runtime), checked: an integer from 1 to 1024, or
    unset. Taichi itself dies with a floating-point exception on 0."""
    from .values import env_int

    return env_int("TAISPH_THREADS", os.environ.get("TAISPH_THREADS"), 1, 1024)


def cpu_threads() -> int:
    """The CPU threads of the running Taichi runtime (1 where its loops are serial)."""
    if serial_loops():
        return 1
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)


# Taichi's CPU back end splits a parallel loop into one contiguous range per thread of at least
# 512 iterations (its make_cpu_multithreaded_range_for pass; ti.loop_config(block_dim=...) does
# not change that): a loop of 256 iterations runs on one thread.
CPU_LOOP_MIN_RANGE = 512


def loop_chunks(n: int, least: int = 256) -> int:
    """How many chunks a reduction over ``n`` particles takes (a chunk an iteration of a parallel
    loop, each reduced serially): ``least``, or on a CPU of several threads enough that Taichi
    gives every thread a share (:data:`CPU_LOOP_MIN_RANGE` a thread); never more than ``n``.
    Measured (2-D dam break, 2 threads, the fused step's forces + corrector + statistics loop):
    with 256 chunks it ran on one thread."""
    chunks = int(least)
    if not serial_loops() and not on_gpu():
        chunks = max(chunks, CPU_LOOP_MIN_RANGE * cpu_threads())
    return max(1, min(chunks, int(n)))


def serial_loops() -> bool:
    """True when the kernels run on one CPU thread (``TAISPH_THREADS=1``, as each MPI rank of a
    full node does, or a one-core machine). Their particle loops are then compiled serial, run
    by the calling thread: Taichi's thread pool wakes a worker for every parallel loop, which
    cost ~90 microseconds a loop (median) on this project's 2-core VM, more than a simple loop
    over 23,018 particles takes (``benchmarks/taichi_loop_overhead.py``); a step of the 2-D dam
    break has 3 to 8 such loops."""
    return bool(_current["serial"])


_gpu_probe: dict = {}


def _probe_gpu() -> tuple[str | None, bool]:
    """The GPU backend Taichi can start here ('cuda', 'vulkan', ...) or None, and whether it
    runs a 64-bit float kernel (a tiny probe: Taichi does not expose the device's caps).

    CUDA is taken when its driver library loads (f64 always). Other backends are probed in a
    child process, because on some machines without a working driver Taichi's Vulkan/OpenGL
    start-up crashes the whole interpreter instead of falling back. ``TAISPH_GPU_BACKEND``
    (cuda, vulkan, opengl, metal) names the one backend to try.
    """
    import ctypes
    import subprocess
    import sys

    want = os.environ.get("TAISPH_GPU_BACKEND", "").strip().lower() or None
    if want is not None and want not in GPU_BACKENDS:
        raise bad("TAISPH_GPU_BACKEND", want, f"one of {GPU_BACKENDS} (or unset: Taichi's ti.gpu)")
    if want in _gpu_probe:
        return _gpu_probe[want]
    result = (None, False)
    cuda = False
    if want in (None, "cuda"):
        try:
            ctypes.CDLL("libcuda.so.1")
            cuda = True
            result = ("cuda", True)
        except OSError:
            pass
    if not cuda and want != "cuda":
        script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_gpu_probe.py")
        env = {**os.environ, "ENABLE_TAICHI_HEADER_PRINT": "False"}
        if want in ("opengl", "gles"):
            env.setdefault("EGL_PLATFORM", "surfaceless")  # else ti.init segfaults headless
        try:
            out = subprocess.run([sys.executable, script, want or "gpu"], capture_output=True, text=True,
                                 timeout=120, env=env)
            name, f64 = None, False
            for line in out.stdout.splitlines():
                if line.startswith("ARCH="):
                    name = line[5:].strip()
                elif line.startswith("F64="):
                    f64 = line[4:].strip() == "True"
            if name in GPU_BACKENDS:
                result = (name, f64)
        except (subprocess.TimeoutExpired, OSError):
            pass
    _gpu_probe[want] = result
    return result


def generation() -> int:
    """The runtime's generation: bumped by every ``ti.init`` taisph makes (a new arch or
    precision); objects that own Taichi fields remember it (see :func:`check_alive`)."""
    return _current["generation"]


def check_alive(gen: int, what: str, recreate: str) -> None:
    """Refuse with a :class:`~taisph.TaisphError` when the runtime of generation ``gen`` (that
    ``what`` was built in) has been reset since: its fields are gone, and Taichi would abort the
    whole process (``struct_llvm.cpp: get_stub``) on the next kernel that touches them."""
    if gen != _current["generation"]:
        arch, prec = _current["key"] or ("?", "?")
        raise TaisphError(
            f"this {what}'s Taichi runtime was reset by a later Simulation with another "
            f"arch/precision (now arch={arch!r}, precision={prec!r}), which freed its fields; "
            f"{recreate}")


def close_open_builders() -> int:
    """Finalize (and free) any Taichi FieldsBuilder left open, e.g. by a KeyboardInterrupt
    before taisph deferred interrupts there; an open builder makes every later kernel raise
    ``Field builder ... is not finalized``. Returns how many were closed."""
    try:
        from taichi.lang import impl

        rt = impl.get_runtime()
        open_ = dict(getattr(rt, "unfinalized_fields_builder", {}) or {})
    except Exception:  # no runtime yet
        return 0
    open_.pop(getattr(impl, "_root_fb", None), None)  # ti.root's builder: open by design
    for fb in open_:
        try:
            fb.finalize().destroy()
        except Exception:  # an empty builder cannot be finalized: forget it
            rt.unfinalized_fields_builder.pop(fb, None)
    return len(open_)


_defer = threading.local()


@contextlib.contextmanager
def deferred_interrupt():
    """Hold SIGINT (Ctrl-C, a notebook's interrupt) until the block is done, then raise the
    KeyboardInterrupt: the state and ``t``/``step`` change together, a FieldsBuilder is never
    left open. Outside the main thread (where Python cannot set handlers) and nested, it is a
    no-op."""
    if getattr(_defer, "depth", 0) or threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    try:
        # the C module's signal(): 3 us a call here against 49 us for signal.signal, which
        # wraps the handlers in enums (this runs twice per step, a 2-D step on 2 ranks is ~2 ms)
        old = _signal.signal(signal.SIGINT, lambda signum, frame: got.append(frame))
    except (ValueError, TypeError):  # no signals here (embedded interpreter)
        yield
        return
    _defer.depth = 1
    try:
        yield
    finally:
        _defer.depth = 0
        _signal.signal(signal.SIGINT, old)
        if got:
            if callable(old):
                old(signal.SIGINT, got[0])
            elif old != signal.SIG_IGN:
                raise KeyboardInterrupt


def actual_arch() -> str | None:
    """The backend Taichi really runs on ('x64', 'cuda', 'vulkan', ...), or None before any
    run: recorded from Taichi's own config after ``ti.init``, so a silent CPU fallback shows."""
    return _current["actual_arch"]


def on_gpu() -> bool:
    """True when the running backend is a GPU one (not the CPU)."""
    return _current["actual_arch"] not in (None, *CPU_ARCHES)


def fuse_steps() -> bool:
    """Whether a step may run as one fused kernel. Not on the SPIR-V backends (Vulkan, OpenGL,
    Metal): SPIR-V lets the driver contract a * b + c into an FMA wherever it likes, and on
    llvmpipe the fused kernel and the separate passes came out different in the last bits
    (measured, dam break dx 0.1, 30 steps in f32: v by 6.5e-6 between rebuilding the lists every
    step and once, 0.0 with the passes separate), so a run depended on its rebuild schedule and
    a resumed run (its first step rebuilds) was not bit-identical. The LLVM backends (CPU, CUDA)
    fuse; the CPU's fused = separate is tests/test_neighbors.py's."""
    return _current["actual_arch"] in NATIVE_POW


def native_pow() -> bool:
    """Whether ``ti.pow`` compiles for the runtime's floats: any f32 run, and f64 on the LLVM
    backends (CPU, CUDA); Vulkan and OpenGL have no 64-bit pow (see :mod:`taisph.fpow`)."""
    key = _current["key"]
    return key is None or key[1] == "f32" or _current["actual_arch"] in NATIVE_POW


def pair_lanes(real=None) -> int:
    """How many pairs the storing pass evaluates at once (WCSPH._store_lanes): 256 bits of them,
    8 in f32 and 4 in f64, on the CPU, which LLVM packs into SIMD instructions, serially or in
    Taichi's parallel loops (the pair records are placed in blocks of ``lanes``,
    :class:`taisph.scheme.PairStore`, so that a block's lanes lie at constant offsets from one
    address; a flat layout was packed only in serial loops: benchmarks/lane_codegen.py); 0 (row
    by row) on a GPU, where each thread takes one pair anyway. ``TAISPH_LANES`` overrides it
    (0: row by row)."""
    env = os.environ.get("TAISPH_LANES")
    if env is not None:
        try:
            lanes = int(env)
        except ValueError:
            lanes = -1
        if lanes < 0 or lanes > 64:
            raise bad("TAISPH_LANES", env, "an integer from 0 (row by row) to 64")
        return lanes
    if on_gpu():
        return 0
    return 4 if real == ti.f64 else 8

