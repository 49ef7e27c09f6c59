"""Where ``taisph run`` and ``taisph resume`` run: in this process on Taichi's threads, or on MPI
ranks that the command starts itself (``--procs``).

``--procs auto`` (the default) takes the fastest configuration this machine has, as measured in
``docs/performance.md``: one MPI rank per core (each rank's loops serial, with the SIMD lane
pass) where mpi4py and an ``mpiexec`` are installed (``pip install "taisph[mpi]"``: the MPICH
wheel puts one beside the interpreter), the run allows it and the scene is large enough to gain;
otherwise this process. A rank count changes nothing in the results (bit for bit the
one-process run, ``tests/test_mpi_run.py``), only the speed. Starting ranks is said in one line on stderr (not with ``--quiet``); the
choice and its reason are written to ``run.json`` (``configuration``).

Nothing here imports mpi4py or starts Taichi.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from .errors import TaisphError

# Below this many particles ``--procs auto`` stays in one process: each rank starts its own
# interpreter and Taichi, and a short step does not hide the exchange. Measured on the 2-core
# VM (``python benchmarks/procs_auto.py``, f64, docs/performance.md): at 4,418 particles 2
# ranks stepped at 0.66 of one thread's rate; at 23,018 at 0.97-1.03 (600 steps) and 1.03-1.11
# (3000 steps), and 1.47 of the 2 threads one process takes by default.
AUTO_MIN_PARTICLES = 10_000
_LAUNCHED_BY = "TAISPH_LAUNCHED_BY"  # the parent's reason, for the ranks' run.json


@dataclass
class Configuration:
    processes: int
    why: str

    def record(self) -> dict:
        """What ``run.json`` says of it."""
        return {"processes": self.processes, "chosen": self.why}


def mpiexec_path() -> str | None:
    """The ``mpiexec`` to start ranks with: the MPICH wheel's, beside this interpreter, or the
    first on ``PATH``."""
    local = Path(sys.executable).parent / "mpiexec"
    if local.exists() and os.access(local, os.X_OK):
        return str(local)
    return shutil.which("mpiexec")


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def parse_procs(text) -> int | None:
    """``--procs``: ``auto`` (None) or a whole number >= 1."""
    if text is None or str(text).strip().lower() == "auto":
        return None
    try:
        n = int(str(text).strip())
    except ValueError:
        n = 0
    if n < 1:
        raise TaisphError(f"--procs={text} is not allowed: 'auto' or a whole number >= 1 "
                          "(processes, i.e. MPI ranks; 1 = this process on Taichi's threads)")
    return n


def _blockers(args, scene=None) -> list[str]:
    """What keeps this run in one process, whatever --procs says (each a short reason)."""
    from .parallel.decomposition import one_process_options

    out = []
    for name, _, _, _, remedy in (one_process_options(scene) if scene is not None else []):
        out.append(f"{name}={getattr(scene, name)!r} runs in one process (a run: {remedy} for "
                   "MPI ranks; a checkpoint keeps its scene)")
    if getattr(args, "arch", "cpu") == "gpu":
        out.append("--arch gpu runs in one process")
    for flag, name in (("render", "--render"), ("live", "--live")):
        if getattr(args, flag, None):
            out.append(f"{name} draws one process's fields in place")
    return out


def _missing_mpi() -> str | None:
    if importlib.util.find_spec("mpi4py") is None:
        return "mpi4py is not installed (pip install \"taisph[mpi]\")"
    if mpiexec_path() is None:
        return "no mpiexec found (pip install mpich)"
    return None


def choose(args, n_particles: int, rank_limit, scene=None) -> Configuration:
    """The configuration of a run: ``args.procs`` (``auto`` or N), the run's other flags, the
    particle count and ``rank_limit()`` (the most ranks the domain can be cut into; called only
    when more than one rank is considered); ``scene``: what of it keeps the run in one process
    (the gradient correction). Under mpiexec the ranks are the launcher's."""
    from .parallel import launched_size

    want = parse_procs(getattr(args, "procs", None))
    size = launched_size()
    if size > 1:
        if want not in (None, size):
            raise TaisphError(f"--procs={want} is not allowed under mpiexec -n {size}: leave "
                              "--procs out there (mpiexec sets the ranks)")
        return Configuration(size, os.environ.get(_LAUNCHED_BY) or f"started by mpiexec -n {size}")
    if want == 1:
        return Configuration(1, "--procs 1")
    blockers = _blockers(args, scene)
    if want is not None:  # an explicit rank count: every reason against it is an error
        missing = _missing_mpi()
        reasons = blockers + ([missing] if missing else [])
        if reasons:
            raise TaisphError(f"--procs={want} is not allowed here: {reasons[0]}; use --procs 1 "
                              "(or leave --procs out)")
        most = int(rank_limit())
        if want > most:
            raise TaisphError(f"--procs={want} is not allowed for this scene: its domain can be "
                              f"cut into at most {most} slabs (each must hold the ghost layer "
                              "and a neighbour cell); use --procs "
                              f"{most} or fewer")
        return Configuration(want, f"--procs {want}")
    # auto
    if blockers:
        return Configuration(1, f"--procs auto: one process ({blockers[0]})")
    if os.environ.get("TAISPH_THREADS"):
        return Configuration(1, f"--procs auto: one process (TAISPH_THREADS="
                                f"{os.environ['TAISPH_THREADS']} is set)")
    cores = usable_cores()
    if cores < 2:
        return Configuration(1, "--procs auto: one process (one core)")
    if n_particles < AUTO_MIN_PARTICLES:
        return Configuration(1, f"--procs auto: one process ({n_particles} particles, fewer "
                                f"than {AUTO_MIN_PARTICLES} gain nothing from ranks)")
    missing = _missing_mpi()
    if missing:
        return Configuration(1, f"--procs auto: one process ({missing})")
    n = min(cores, int(rank_limit()))
    if n < 2:
        return Configuration(1, "--procs auto: one process (the domain takes one rank)")
    return Configuration(n, f"--procs auto: {n} MPI ranks, one a core")


def choose_resume(args, ranks: int, scene=None) -> Configuration:
    """The configuration of ``taisph resume``: ``--procs auto`` continues on as many ranks as
    the run that wrote the checkpoint had (``ranks``; the domain took them), at most one a core,
    under the same conditions as :func:`choose`; the checkpoint's particles are those ranks'.
    ``scene``: what of the checkpoint's scene keeps it in one process (its parameters)."""
    if parse_procs(getattr(args, "procs", None)) is None and ranks < 2:
        return Configuration(1, "--procs auto: one process (a one-process checkpoint)")
    auto = parse_procs(getattr(args, "procs", None)) is None
    # auto: the ranks of the run (the domain took them); N: the ranks check N themselves
    return choose(args, AUTO_MIN_PARTICLES, (lambda: ranks) if auto else (lambda: 10**9),
                  scene=scene)


def rank_env(processes: int, env: dict | None = None) -> dict:
    """The environment of ranks started by taisph: ``TAISPH_THREADS`` = the usable cores / ranks
    unless it is set (the ranks' own default counts every core of the node, not this process's
    affinity), no launcher variables of an outer mpiexec, and this taisph importable."""
    env = {k: v for k, v in (os.environ if env is None else env).items()
           if not k.startswith(("PMI_", "PMIX_", "OMPI_", "HYDRA_"))}
    env.setdefault("TAISPH_THREADS", str(max(1, usable_cores() // int(processes))))
    here = str(Path(__file__).resolve().parent.parent)
    if not _installed(here):  # a source tree: the ranks import this one
        env["PYTHONPATH"] = os.pathsep.join([here] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _installed(path: str) -> bool:
    import site

    dirs = list(site.getsitepackages()) + [site.getusersitepackages()]
    return any(os.path.realpath(path) == os.path.realpath(d) for d in dirs)


def relaunch(config: Configuration, command: str, argv: list[str]):
    """Become ``mpiexec -n N python -m taisph COMMAND ARGV --procs N``: this process is replaced
    (exec), so signals (Ctrl-C, a scheduler's SIGTERM) reach mpiexec, which passes them to the
    ranks, its exit status is the command's, and nothing of this process stays in memory.
    Standard input is closed for the ranks (mpiexec would pass it to rank 0)."""
    cmd = [mpiexec_path(), "-n", str(config.processes), sys.executable, "-m", "taisph",
           command, *argv, "--procs", str(config.processes)]
    env = rank_env(config.processes)
    env[_LAUNCHED_BY] = config.why
    sys.stdout.flush()
    sys.stderr.flush()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.execve(cmd[0], cmd, env)
