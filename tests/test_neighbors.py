"""The cell-list neighbour loop finds exactly the brute-force pairs (mixed radii, periodic axes)."""
import numpy as np
import pytest
import taichi as ti

import taisph
from taisph.neighbors import brute_force_pairs
from conftest import periodic_box


def neighbor_signature(sim, source="cells", rebuild=True):
    """Per particle (scene order): number of j != i with r < 2 h_ij, and sum of (id_j + 1)^2,
    through the cell search or the neighbour lists (``source``), rebuilt first or as they are."""
    s = sim.solver
    search = sim.cells if source == "cells" else sim.neighbors
    n = sim.n
    cnt = ti.field(ti.i32, n)
    chk = ti.field(ti.f64, n)

    @ti.func
    def task(i, j, x_ij, r, acc: ti.template()):
        h_ij = 0.5 * (acc.h_i + s.h_of(j))
        if j != i and r < 2.0 * h_ij:
            acc.n += 1
            acc.c += ti.cast(s.id[j] + 1, ti.f64) ** 2

    @ti.kernel
    def run(ns: ti.i32, cutoff: float):
        for i in range(n):
            acc = ti.Struct(n=0, c=ti.cast(0.0, ti.f64), h_i=s.h_of(i))
            search.for_each_neighbor(i, ns, cutoff, task, acc)
            cnt[i] = acc.n
            chk[i] = acc.c

    if rebuild:
        sim.rebuild_neighbors()
    run(sim.neighbors.search_range(sim.max_support), sim.max_support)
    order = np.argsort(s.id.to_numpy())
    return cnt.to_numpy()[order], chk.to_numpy()[order]


def brute_signature(sim, source="cells"):
    """As neighbor_signature, by brute force; the lists leave out wall-wall pairs by design."""
    snap = sim.snapshot()
    h = sim.params.alpha * snap["rad"]
    cutoff = 2.0 * 0.5 * (h[:, None] + h[None, :])
    per = [sim.cells.length[k] if p else None for k, p in enumerate(sim.params.periodic)]
    pairs = brute_force_pairs(snap["x"].astype(np.float64), cutoff, per)
    wall = snap["kind"] == taisph.WALL
    cnt = np.zeros(sim.n, int)
    chk = np.zeros(sim.n)
    for i, j in pairs:
        if source == "lists" and wall[i] and wall[j]:
            continue
        cnt[i] += 1
        chk[i] += (j + 1) ** 2
    return cnt, chk


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_periodic_mixed_radii_equals_brute_force(dim):
    n_side = {1: 40, 2: 16, 3: 16}[dim]
    scene = periodic_box(dim, n_side, rad_ratio=2, jitter=0.3, seed=dim)
    sim = taisph.Simulation(scene, precision="f64")
    for source in ("cells", "lists"):  # one Simulation, both searches
        cnt, chk = neighbor_signature(sim, source)
        bcnt, bchk = brute_signature(sim, source)
        assert cnt.min() > 0
        np.testing.assert_array_equal(cnt, bcnt, err_msg=source)
        np.testing.assert_array_equal(chk, bchk, err_msg=source)


def test_walls_and_outliers_equal_brute_force():
    scene = taisph.scenes.dam_break(dx=0.1, a=1.0)
    rng = np.random.default_rng(3)
    # shake the water and throw a few particles above the domain's top (clamped to edge cells)
    part = scene._parts[0]
    part["x"] = part["x"] + rng.uniform(-0.03, 0.03, part["x"].shape)
    part["x"][:5, 1] = scene.domain[1][1] - 1e-3
    sim = taisph.Simulation(scene, precision="f64")
    x = sim.state.x.to_numpy()
    x[:3, 1] += 5.0  # outside the domain: still found correctly
    sim.state.x.from_numpy(x)
    for source in ("cells", "lists"):  # one Simulation, both searches
        cnt, chk = neighbor_signature(sim, source)
        bcnt, bchk = brute_signature(sim, source)
        np.testing.assert_array_equal(cnt, bcnt, err_msg=source)
        np.testing.assert_array_equal(chk, bchk, err_msg=source)


def test_growing_radius_widens_the_search():
    scene = periodic_box(2, 40, jitter=0.2, radvary=True)
    sim = taisph.Simulation(scene, precision="f64")
    rad = sim.state.rad.to_numpy()
    rad[::7] *= 2.5  # some particles grow past the initial cell size
    sim.state.rad.from_numpy(rad)
    sim.max_support = 2.0 * sim.params.alpha * rad.max()
    assert sim.cells.search_range(sim.max_support) >= 2
    # the rows no longer fit the lists sized at the start: those particles use the cell search
    with pytest.warns(RuntimeWarning, match="do not fit the neighbour lists"):
        cnt, chk = neighbor_signature(sim, "lists")
    assert sim.neighbor_spills > 0
    bcnt, bchk = brute_signature(sim, "lists")
    np.testing.assert_array_equal(cnt, bcnt)
    np.testing.assert_array_equal(chk, bchk)


def test_cell_order_is_deterministic_and_by_cell():
    scene = periodic_box(2, 20, jitter=0.4, seed=5)
    sim = taisph.Simulation(scene, precision="f64")
    sim.evaluate()
    ids1 = sim.state.id.to_numpy().copy()
    sim.evaluate()
    np.testing.assert_array_equal(ids1, sim.state.id.to_numpy())
    cells = sim.cells.cell_of.to_numpy()
    sim.cells.build()
    cells = sim.cells.cell_of.to_numpy()
    assert np.all(np.diff(cells) >= 0)  # the state is stored cell by cell


@pytest.mark.parametrize("dim", [2, 3])
def test_fixed_radius_searches_one_cell_each_side(dim, precision):
    """h read back in f32 must not widen the search to 2 cells (a 2-3x slowdown in 3-D)."""
    sim = taisph.Simulation(taisph.scenes.dam_break(dim=dim, dx=0.1), precision=precision)
    sim.run(steps=3)
    assert sim.cells.search_range(sim.max_support) == 1


def _falling_block(skin=None):
    """A water block thrown at a wall box: every particle moves fast, lists go stale quickly."""
    s = taisph.Scene(dim=2, rho0=1000.0, c0=40.0, gravity=(0.0, -9.81), av_alpha=0.1,
                     domain=((-0.2, -0.2), (1.2, 1.2)))
    s.add_block((0.2, 0.2), (0.6, 0.6), 0.025, v=(1.5, -2.0))
    s.add_wall_box((0.0, 0.0), (1.0, 1.0), 0.025, layers=3)
    return s


def test_lists_stay_exact_between_rebuilds():
    """Lists built for support + skin still hold every pair within the support several steps
    after the build (Verlet 1967): checked against brute force at a step without a rebuild."""
    sim = taisph.Simulation(_falling_block(), precision="f64")
    sim.run(steps=60)
    assert 3 <= sim.neighbor_rebuilds < 40  # lists are reused, and rebuilt as particles move
    while sim.neighbors.disp == 0.0:  # stop at a step whose lists are not fresh
        sim.step()
    assert sim.neighbors.disp > 0.05 * sim.neighbors.skin_length
    cnt, chk = neighbor_signature(sim, "lists", rebuild=False)
    bcnt, bchk = brute_signature(sim, "lists")
    np.testing.assert_array_equal(cnt, bcnt)
    np.testing.assert_array_equal(chk, bchk)


def test_rebuild_schedule_does_not_change_the_run():
    """Rows sorted by id: rebuilding every step (skin 0) or every few steps gives the same run
    bit for bit, so restarts and MPI ranks may rebuild whenever they like."""
    snaps = []
    for skin in (0.0, 0.3):
        sim = taisph.Simulation(_falling_block(), precision="f64", neighbor_skin=skin)
        sim.run(steps=40)
        snaps.append((sim.snapshot(), sim.neighbor_rebuilds))
    (a, rebuilds_a), (b, rebuilds_b) = snaps
    assert rebuilds_a == 41 and rebuilds_b < 20
    for k in ("x", "v", "rho", "p"):
        np.testing.assert_array_equal(a[k], b[k])


def test_bad_neighbor_skin_is_refused():
    with pytest.raises(taisph.TaisphError, match="neighbor_skin"):
        taisph.Simulation(_falling_block(), neighbor_skin=-0.1, preflight=False)


def test_refused_grid_leaves_the_runtime_usable():
    """A domain too large for the cell grid is refused while the fields are being placed; the
    half-built field tree must not break the next simulation's kernels."""
    s = taisph.Scene(dim=3, domain=((0, 0, 0), (1e3, 1e3, 1e3)), rho0=1.0, c0=10.0)
    s.add_block((0, 0, 0), (0.1, 0.1, 0.1), 0.02)
    with pytest.raises(taisph.TaisphError, match="neighbour cells"):
        taisph.Simulation(s, preflight=False)
    sim = taisph.Simulation(_falling_block(), precision="f64")
    sim.run(steps=2)
    assert sim.step_count == 2


@pytest.mark.parametrize("density,half,lanes", [("continuity", True, 0), ("continuity", True, 4),
                                                ("summation", True, 4), ("continuity", False, 0)])
def test_fused_step_equals_the_separate_kernels(density, half, lanes, monkeypatch):
    """A step without a list rebuild runs as one kernel (with stored pair terms, the forces,
    corrector and statistics in one loop; the pairs row by row or in lanes): it must equal, bit
    for bit, the same step launched kernel by kernel."""
    monkeypatch.setenv("TAISPH_LANES", str(lanes))
    snaps = []
    for fuse in (True, False):
        scene = _falling_block().replace(density=density, delta=0.0 if half else 0.1)
        # the second Simulation takes the closed first one's compiled parts (the same
        # compile-time key; Simulation.close, tests/test_reruns.py): no second compilation
        sim = taisph.Simulation(scene, precision="f64", half_pairs=half)
        sim._fuse = fuse
        sim.run(steps=40)
        snaps.append(sim.snapshot())
        if fuse:
            sim.close()
    assert 40 > sim.neighbor_rebuilds > 1  # both paths were taken in the fused run
    for k in ("x", "v", "rho", "p", "a"):
        np.testing.assert_array_equal(snaps[0][k], snaps[1][k])


def _energy_viscous_box(**kw):
    """Energy equation + laminar viscosity + mixed radii in a periodic box: every optional slot
    of the pair terms (v.gradW, Pi_ij, K_ij |v|^2) and the radius test are compiled in."""
    s = taisph.Scene(dim=2, domain=((0.0, 0.0), (1.0, 1.0)), periodic=(True, True), rho0=1.0,
                     c0=1.0, energy=True, eos="ideal_gas", nu=0.01, av_alpha=1.0,
                     density="summation", **kw)
    s.add_block((0.0, 0.0), (0.5, 1.0), 0.05, e=1.0, v=(0.3, 0.0))
    s.add_block((0.5, 0.0), (1.0, 1.0), 0.075, e=2.0, v=(-0.3, 0.1))
    rng = np.random.default_rng(1)
    for part in s._parts:
        part["x"] = (part["x"] + rng.uniform(-0.01, 0.01, part["x"].shape)) % 1.0
    return s


@pytest.mark.parametrize("make", [
    _falling_block,  # walls, AV, continuity + delta-SPH
    lambda: taisph.scenes.sod_shock_tube(n=200),  # 1-D gas, energy, local sound speed
    lambda: taisph.scenes.poiseuille(ny=16),  # laminar viscosity with no-slip walls
    _energy_viscous_box,
    # eq. (63) viscosity and eq. (64) conduction (an antisymmetric channel)
    lambda: taisph.scenes.sod_shock_tube(n=200, av_form="signal", conduction=1.0),
    # eqs. (71), (72): the grad-h form's vector force and its antisymmetric v . d_ij channel
    lambda: _energy_viscous_box(h_pairing="kernel_average", pressure_form="grad_h"),
    lambda: taisph.scenes.mixed_radius_rest(dx=0.0625, relax=0, h_pairing="kernel_average",
                                            pressure_form="grad_h", grade=0.0),
    # Pi_ij against walls across the wall only (eq. 69) or not at all (eq. 70): the column
    # stands on the floor against the back wall from the start
    lambda: taisph.scenes.dam_break(dx=0.1).replace(av_walls="normal"),
    lambda: taisph.scenes.dam_break(dx=0.1).replace(av_walls="none"),
], ids=["falling_block", "sod", "poiseuille", "energy_viscous_mixed", "sod_signal_conduction",
        "grad_h_energy_mixed", "grad_h_tank", "dam_break_av_walls_normal", "dam_break_av_walls_none"])
def test_pairs_evaluated_once_equal_both_sides(make, monkeypatch):
    """Each fluid pair evaluated once, its terms stored and read back with the antisymmetric
    ones negated, gives the run of evaluating the pair from both sides bit for bit: the pairs
    stored row by row (0: the GPU's way), in SIMD lanes (4: f64 on the CPU; in blocks where the
    loops are parallel, flat where serial), or 3 at a time (partial blocks). (The both-sided run does not depend on the lanes: it is made once.)"""
    monkeypatch.setenv("TAISPH_LANES", "0")
    sim = taisph.Simulation(make(), precision="f64", half_pairs=False)
    assert sim.solver.half_pairs is False
    sim.run(steps=30)
    both = sim.snapshot()
    for lanes in (0, 3, 4):
        monkeypatch.setenv("TAISPH_LANES", str(lanes))
        sim = taisph.Simulation(make(), precision="f64", half_pairs=True)
        assert sim.solver.half_pairs is True and sim.solver.lanes == lanes
        sim.run(steps=30)
        once = sim.snapshot()
        assert np.abs(once["a"]).max() > 0
        for k in once:
            if isinstance(once[k], np.ndarray):
                np.testing.assert_array_equal(once[k], both[k], err_msg=f"lanes {lanes}: {k}")


def test_pair_links_point_at_the_partner_row():
    """rev[q] of row i: slot p > 0 where row i holds the pair (a higher id; own_i[p] = i,
    own_q[p] = q, the slots of the pairs numbered 1 .. n_own), 0 for i itself, -(p + 2) with
    the slot p of row j's entry listing i for a lower id, -1 for a wall (evaluated when row i
    sums)."""
    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.05), precision="f64", half_pairs=True)
    sim.run(steps=5)
    nl = sim.neighbors
    start, count = nl.start.to_numpy(), nl.count.to_numpy()
    nbr, rev = nl.nbr.to_numpy(), nl.rev.to_numpy()
    own_i, own_q, n_own = nl.own_i.to_numpy(), nl.own_q.to_numpy(), int(nl.n_own.to_numpy())
    pid, kind = sim.state.id.to_numpy(), sim.state.kind.to_numpy()
    assert (count >= 0).all()
    own = lower = walls = selves = 0
    seen = set()
    for i in np.nonzero(kind == taisph.FLUID)[0]:
        for q in range(start[i], start[i] + count[i]):
            j, code = nbr[q], rev[q]
            if kind[j] != taisph.FLUID:
                assert code == -1
                walls += 1
            elif j == i:
                assert code == 0
                selves += 1
            elif pid[j] < pid[i]:
                p = -code - 2
                assert 1 <= p <= n_own and own_i[p] == j and nbr[own_q[p]] == i
                lower += 1
            else:
                assert 1 <= code <= n_own and own_i[code] == i and own_q[code] == q
                seen.add(int(code))
                own += 1
    assert selves == (kind == taisph.FLUID).sum()
    assert lower > 1000 and walls > 100 and own == lower == n_own == len(seen)


def test_pairs_evaluated_once_with_rows_that_do_not_fit():
    """Rows that overflow the lists use the cell search and evaluate their pairs themselves;
    entries pointing at such a row (rev = -1) do too: still the both-sided sums, bit for bit."""
    out = []
    for half in (True, False):
        sim = taisph.Simulation(periodic_box(2, 40, jitter=0.2, radvary=True), precision="f64",
                                half_pairs=half)
        rad = sim.state.rad.to_numpy()
        rad[::7] *= 2.5
        sim.state.rad.from_numpy(rad)
        rng = np.random.default_rng(3)  # a state with forces: random velocities and densities
        sim.state.v.from_numpy(rng.normal(0, 0.5, (sim.n, 2)))
        sim.state.rho.from_numpy(1.0 + rng.uniform(-0.02, 0.02, sim.n))
        sim.max_support = 2.0 * sim.params.alpha * rad.max()
        sim.neighbors.stale = True
        with pytest.warns(RuntimeWarning, match="do not fit the neighbour lists"):
            sim.evaluate()
        assert sim.neighbor_spills > 0
        if half:
            assert (sim.neighbors.rev.to_numpy()[:sim.neighbors.start.to_numpy()[-1]] == -1).any()
        order = np.argsort(sim.state.id.to_numpy())
        out.append([sim.state.a.to_numpy()[order], sim.state.drho.to_numpy()[order]])
    for u, w in zip(*out):
        np.testing.assert_array_equal(u, w)
    assert np.abs(out[0][0]).max() > 0


def test_pairs_past_the_slots_are_evaluated_in_both_rows(monkeypatch):
    """The pair slots are sized by the first build's pairs; a build with more pairs than slots
    (here from the start: a margin of 0.6, as a later, denser build would meet PAIR_MARGIN) gives the
    rest none, and both rows evaluate them, as for a wall: the same bits as slots for all, and
    the lists count as incomplete (no fused step: a row would read v_j as it is corrected)."""
    import taisph.neighbors as nbm
    from taisph.simulation import clear_pool

    clear_pool()  # fresh lists, sized with the margins below
    snaps = []
    for margin, extra in ((nbm.PAIR_MARGIN, nbm.PAIR_EXTRA), (0.6, 0)):
        monkeypatch.setattr(nbm, "PAIR_MARGIN", margin)
        monkeypatch.setattr(nbm, "PAIR_EXTRA", extra)
        if extra == 0:
            with pytest.warns(RuntimeWarning, match="have no pair slot"):
                sim = taisph.Simulation(_falling_block(), precision="f64", half_pairs=True)
        else:
            sim = taisph.Simulation(_falling_block(), precision="f64", half_pairs=True)
        fused = []
        sim._fused, original = (lambda h: (fused.append(h), original(h))[1]), sim._fused
        sim.run(steps=30)
        nl = sim.neighbors
        if extra == 0:
            assert not fused  # every step as separate kernels
            assert nl.pair_spills > 0 and not nl.complete(sim.max_support)
            assert int(nl.n_own.to_numpy()) == nl.pair_slots - nl.pair_pad
        else:
            assert nl.pair_spills == 0 and fused
        snaps.append(sim.snapshot())
        kept = sim  # (not closed: a closed Simulation's lists would serve the next one)
    for k in ("x", "v", "rho", "p", "a"):
        np.testing.assert_array_equal(snaps[0][k], snaps[1][k])
    assert kept.neighbor_rebuilds > 1


def test_count_pass_counts_the_fluid_pairs_the_link_stores():
    """The first build sizes the pair slots (placed with the lists, one tree) by the fluid pairs
    its count pass meets, each once (j's id above i's): the pairs the link then gives slots to,
    and brute force's fluid pairs within the lists' cutoff (support + skin), halved."""
    sim = taisph.Simulation(_falling_block(), precision="f64", half_pairs=True)
    sim.run(steps=7)
    sim.rebuild_neighbors()  # count, fill and link at the current positions
    nl = sim.neighbors
    snap = sim.snapshot()
    x = snap["x"][snap["kind"] == taisph.FLUID].astype(np.float64)
    both_ways = brute_force_pairs(x, sim.max_support + nl.skin_length)
    assert nl.spills == 0 and nl.pair_spills == 0
    assert len(both_ways) > 10 * len(x)
    assert int(nl.pairs_seen.to_numpy()) == nl.pairs_counted == len(both_ways) // 2
    assert int(nl.n_own.to_numpy()) == nl.pairs_counted < nl.pair_slots


@pytest.mark.parametrize("bad_value", ["yes", 1, 0.5])
def test_bad_half_pairs_is_refused(bad_value):
    with pytest.raises(taisph.TaisphError, match="half_pairs"):
        taisph.Simulation(_falling_block(), half_pairs=bad_value, preflight=False)


@pytest.mark.slow
def test_lanes_equal_rows_through_the_impact(monkeypatch):
    """A long run: the dam break through its impact on the far wall (thousands of steps, list
    rebuilds all along) ends with the same bits with the pairs stored in SIMD lanes as row by
    row."""
    snaps = []
    for lanes in ("8", "0"):
        monkeypatch.setenv("TAISPH_LANES", lanes)
        sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.04), precision="f32")
        assert sim.solver.lanes == int(lanes)
        sim.run(t_end=0.8)
        snaps.append(sim.snapshot())
    assert sim.step_count > 1000 and sim.neighbor_rebuilds > 50
    assert snaps[0]["x"][:, 0].max() > 3.5  # the front reached the far wall (x = 4)
    for k in ("x", "v", "rho", "p"):
        np.testing.assert_array_equal(snaps[0][k], snaps[1][k], err_msg=k)
