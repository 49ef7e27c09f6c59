"""``--procs`` (taisph.launch): which configuration ``taisph run`` / ``taisph resume`` take, and
the rank limit the launcher uses, held equal to the check the ranks make themselves.
The runs on ranks it starts are in tests/test_mpi_run.py."""
import argparse
import math

import pytest
from hypothesis import given, settings, strategies as st

from taisph import launch, scenes
from taisph.errors import TaisphError
from taisph.parallel.decomposition import check_ranks, most_ranks


def args(**kw):
    base = dict(procs="auto", arch="cpu", render=None, live=False)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.fixture
def machine(monkeypatch):
    """A 4-core machine with mpi4py and mpiexec, outside mpiexec, TAISPH_THREADS unset."""
    for var in ("TAISPH_THREADS", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(launch, "usable_cores", lambda: 4)
    monkeypatch.setattr(launch, "_missing_mpi", lambda: None)
    return monkeypatch


BIG = launch.AUTO_MIN_PARTICLES


def test_auto_takes_one_rank_a_core_where_it_can(machine):
    c = launch.choose(args(), BIG, lambda: 100)
    assert c.processes == 4 and "4 MPI ranks" in c.why
    assert launch.choose(args(), BIG, lambda: 3).processes == 3  # the domain's limit
    assert launch.choose(args(), BIG, lambda: 1).processes == 1


@pytest.mark.parametrize("change,reason", [
    (dict(render="png"), "--render"), (dict(live=True), "--live"), (dict(arch="gpu"), "gpu"),
])
def test_auto_stays_in_one_process_for_what_ranks_cannot_do(machine, change, reason):
    c = launch.choose(args(**change), BIG, lambda: 100)
    assert c.processes == 1 and reason in c.why
    # asked for explicitly, the same is an error naming the flag and the way out
    with pytest.raises(TaisphError, match=rf"--procs=2 is not allowed here: .*{reason}.*--procs 1"):
        launch.choose(args(procs="2", **change), BIG, lambda: 100)


def test_the_gradient_correction_keeps_a_run_in_one_process(machine):
    """DistributedSimulation refuses gradient_correction=True (the ghosts lack L_j): --procs auto
    stays in one process for such a scene (the tank's default), --procs 2 names the keyword."""
    tank = scenes.hydrostatic_tank(dx=0.1)
    assert tank.gradient_correction
    c = launch.choose(args(), BIG, lambda: 100, tank)
    assert c.processes == 1 and "gradient_correction" in c.why
    with pytest.raises(TaisphError, match=r"--procs=2 is not allowed here: gradient_correction"):
        launch.choose(args(procs="2"), BIG, lambda: 100, tank)
    plain = scenes.hydrostatic_tank(dx=0.1, gradient_correction=False)
    assert launch.choose(args(), BIG, lambda: 100, plain).processes == 4


def test_auto_stays_in_one_process_when_ranks_gain_nothing_or_cannot_start(machine):
    assert launch.choose(args(), BIG - 1, lambda: 100).processes == 1  # small: measured slower
    machine.setattr(launch, "usable_cores", lambda: 1)
    assert "one core" in launch.choose(args(), BIG, lambda: 100).why
    machine.setattr(launch, "usable_cores", lambda: 4)
    machine.setattr(launch, "_missing_mpi", lambda: "mpi4py is not installed")
    c = launch.choose(args(), BIG, lambda: 100)
    assert c.processes == 1 and "mpi4py" in c.why
    with pytest.raises(TaisphError, match="mpi4py"):
        launch.choose(args(procs="2"), BIG, lambda: 100)
    machine.setattr(launch, "_missing_mpi", lambda: None)
    machine.setenv("TAISPH_THREADS", "1")  # the user chose the threads of one process
    c = launch.choose(args(), BIG, lambda: 100)
    assert c.processes == 1 and "TAISPH_THREADS" in c.why
    assert launch.choose(args(procs="1"), BIG, lambda: 100).processes == 1


def test_under_mpiexec_the_launcher_sets_the_ranks(machine):
    machine.setenv("PMI_SIZE", "2")
    assert launch.choose(args(), 10, lambda: 1).processes == 2
    assert launch.choose(args(procs="2"), 10, lambda: 1).processes == 2
    with pytest.raises(TaisphError, match=r"--procs=3 is not allowed under mpiexec -n 2"):
        launch.choose(args(procs="3"), 10, lambda: 1)


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5", ""])
def test_bad_procs_are_refused(bad):
    with pytest.raises(TaisphError, match=rf"--procs={bad} is not allowed: 'auto' or a whole number"):
        launch.parse_procs(bad)


def test_resume_auto_follows_the_checkpoints_ranks(machine):
    assert launch.choose_resume(args(), 1).processes == 1
    assert launch.choose_resume(args(), 2).processes == 2
    assert launch.choose_resume(args(), 8).processes == 4  # at most one a core
    assert launch.choose_resume(args(procs="3"), 1).processes == 3
    assert launch.choose_resume(args(procs="3"), 2).processes == 3  # any count resumes a set


def test_explicit_procs_beyond_the_domain_is_refused_before_any_rank_starts(machine):
    with pytest.raises(TaisphError, match=r"--procs=3 is not allowed for this scene: .* at most 2"):
        launch.choose(args(procs="3"), BIG, lambda: 2)


def test_the_line_before_the_ranks_start(capsys):
    from taisph.cli import _say_ranks

    _say_ranks(argparse.Namespace(quiet=False, configuration=launch.Configuration(
        2, "--procs auto: 2 MPI ranks, one a core")))
    assert capsys.readouterr().err == ("taisph: running on 2 MPI ranks (--procs auto: 2 MPI ranks, "
                                       "one a core); --procs 1 runs in this process\n")
    _say_ranks(argparse.Namespace(quiet=True, configuration=launch.Configuration(2, "x")))
    assert capsys.readouterr().err == ""


def test_rank_environment(monkeypatch):
    monkeypatch.setattr(launch, "usable_cores", lambda: 4)
    env = launch.rank_env(2, {"PMI_SIZE": "3", "HYDRA_X": "1", "HOME": "/h"})
    assert env["TAISPH_THREADS"] == "2" and env["HOME"] == "/h"  # the cores shared, not oversubscribed
    assert not any(k.startswith(("PMI_", "HYDRA_")) for k in env)  # no outer launcher's variables
    assert launch.rank_env(2, {"TAISPH_THREADS": "1"})["TAISPH_THREADS"] == "1"  # the user's


@settings(max_examples=200, deadline=None)
@given(length=st.floats(0.05, 20), cell=st.floats(0.01, 1), passes=st.integers(2, 3),
       skin=st.floats(0.01, 0.5), n=st.integers(1, 10_000))
def test_most_ranks_is_what_check_ranks_accepts(length, cell, passes, skin, n):
    width = passes * cell + skin * cell
    limit = most_ranks(length, cell, width, n)
    if limit > 1 or math.floor(length / width * (1 + 1e-12)) >= 1:
        check_ranks(limit, 0, length, cell, width, n)  # accepted
    with pytest.raises(TaisphError):
        check_ranks(limit + 1, 0, length, cell, width, n)


def test_a_resume_of_a_corrected_run_stays_in_one_process(machine):
    """taisph resume --procs auto|N reads the checkpoint's scene: gradient_correction keeps it
    in one process (auto) or is named (N) before any rank starts, with advice a resume can
    follow (no --set)."""
    import types

    corrected = types.SimpleNamespace(gradient_correction=True)
    assert launch.choose_resume(args(), 2).processes == 2  # without it: the checkpoint's ranks
    c = launch.choose_resume(args(), 2, corrected)
    assert c.processes == 1 and "a checkpoint keeps its scene" in c.why
    with pytest.raises(TaisphError, match="--procs=2 is not allowed here: gradient_correction"):
        launch.choose_resume(args(procs="2"), 2, corrected)


def test_rank_limit_of_a_scene():
    from taisph.parallel.driver import rank_limit

    # the narrow tank that tests/test_mpi_run.py sees refused on 3 ranks by the ranks themselves
    assert rank_limit(scenes.hydrostatic_tank(width=0.1, depth=0.1, dx=0.02,
                                              gradient_correction=False)) == 2
    # the ranks refuse the gradient correction (the tank's 2-D default) on any count
    assert rank_limit(scenes.hydrostatic_tank(width=0.1, depth=0.1, dx=0.02)) == 1
    # the 2-D dam break of the benchmark: a tank 4 long, kernel support 2 h = 0.0226
    assert rank_limit(scenes.dam_break(dx=0.01)) > 16


@pytest.mark.parametrize("option", [o[0] for o in __import__(
    "taisph.parallel.decomposition", fromlist=["ONE_PROCESS_OPTIONS"]).ONE_PROCESS_OPTIONS])
def test_each_one_process_option_is_refused_alike_everywhere(machine, option):
    """One table (``ONE_PROCESS_OPTIONS``) gives the options the ranks refuse: with each of them
    on, DistributedSimulation refuses the scene naming the option and its remedy, rank_limit is 1,
    --procs auto stays in one process and --procs 2 is an error naming it, and the --procs help
    lists it; off, none of that happens."""
    from taisph.cli import make_parser
    from taisph.parallel import DistributedSimulation
    from taisph.parallel.decomposition import ONE_PROCESS_OPTIONS
    from taisph.parallel.driver import rank_limit

    name, off, _, _, remedy = next(o for o in ONE_PROCESS_OPTIONS if o[0] == option)
    plain = scenes.dam_break(dx=0.1).replace(gradient_correction=False, kernel_sum_correction=0)
    on = plain.replace(**{name: True if isinstance(off, bool) else 2})
    with pytest.raises(TaisphError, match=rf"{name}=.*MPI ranks.*{remedy}"):
        DistributedSimulation(on)
    assert rank_limit(on) == 1 and rank_limit(plain) > 1
    c = launch.choose(args(), BIG, lambda: 100, on)
    assert c.processes == 1 and name in c.why and remedy in c.why
    with pytest.raises(TaisphError, match=rf"--procs=2 is not allowed here: {name}"):
        launch.choose(args(procs="2"), BIG, lambda: 100, on)
    assert launch.choose(args(), BIG, lambda: 100, plain).processes == 4
    helps = [a.help for sp in make_parser()._subparsers._group_actions[0].choices.values()
             for a in sp._actions if "--procs" in a.option_strings]
    assert len(helps) == 2 and all(name in " ".join(h.split()) for h in helps)
