"""``liquidplay solve``: genome and operator invariants, determinism across executors, a found
solution that wins when replayed as ``check`` replays it, and one-line errors for bad input."""

import json
import math

import numpy as np
import pytest

from liquidplay import cli
from liquidplay.check import check_level, check_paths
from liquidplay.level import parse_level
from liquidplay.solve import (DigGene, Evaluator, GAConfig, SearchSpace, TapGene, crossover, evolve,
                              jitter, mutate, random_genome, random_search, replay_wins, robustness,
                              to_actions, to_solution, write_solution)
from liquidplay.solve.genome import MAX_POINTS, MIN_POINTS, dig_length, planned_genome, start_frames
from liquidplay.solve.operators import EXPLOIT_RATES, MutationRates, extend, retime
from liquidplay.solve.report import level_text
from liquidplay.solve.routes import Routes, simplify

# A pool resting on a thin dirt plate above a drain: a stroke through the plate wins, one beside it
# does not. Small (about 100 particles, 6 s rollouts) so that a search of a few rollouts is quick.
PLATE = {
    "format": 1,
    "name": "plate",
    "world": {"size": [200, 160], "spacing": 6, "seed": 3, "time_limit": 10, "par_time": 4},
    "terrain": {"cell_size": 20, "rows": ["R........R", "R........R", "R........R", "RRR####RRR",
                                          "R........R", "R........R", "R........R", "RRRRRRRRRR"]},
    "pools": [{"fluid": "water", "box": [62, 12, 138, 58]}],
    "drains": [{"id": "drain", "box": [40, 100, 160, 138], "amount": 20}],
    "ducks": [{"id": "duck", "position": [100, 92], "radius": 10, "amount": 3}],
}
HORIZON = 360  # frames: 6 s
MAX_FRAME = 60


def plate_text(**changes) -> str:
    return json.dumps(dict(PLATE, **changes))


def plate_space(**changes) -> SearchSpace:
    return SearchSpace.from_level(parse_level(plate_text(**changes)), MAX_FRAME)


def assert_valid(genome, space):
    assert 1 <= len(genome) <= space.max_actions
    w, h = space.size
    lo, hi = space.radius_range
    for g in genome:
        assert 0 <= g.frame <= space.max_frame and isinstance(g.frame, int)
        if isinstance(g, DigGene):
            assert space.digging
            assert MIN_POINTS <= len(g.points) <= MAX_POINTS
            assert all(0 <= x <= w and 0 <= y <= h for x, y in g.points)
            assert lo <= g.radius <= hi
        else:
            assert isinstance(g, TapGene) and 0 <= g.target < len(space.taps)
    # Every genome is a valid recorded solution of the level.
    parse_level(dict(PLATE, spouts=SPOUTS, solution=to_solution(genome, space)))


SPOUTS = [{"id": "s1", "fluid": "water", "position": [30, 20], "tap_to_release": True, "enabled": False, "count": 30},
          {"id": "s2", "fluid": "water", "position": [170, 20], "tap_to_release": True, "enabled": False, "count": 30}]


def test_random_mutated_and_crossed_genomes_keep_every_invariant():
    space = plate_space(spouts=SPOUTS)
    assert len(space.taps) == 2
    rng = np.random.default_rng(5)
    pop = [random_genome(rng, space) for _ in range(15)] + [planned_genome(rng, space) for _ in range(15)]
    kinds = set()
    for _ in range(400):
        a, b = pop[int(rng.integers(len(pop)))], pop[int(rng.integers(len(pop)))]
        rates = EXPLOIT_RATES if rng.random() < 0.5 else MutationRates()
        child = mutate(rng, crossover(rng, a, b, space), space, rates)
        assert_valid(child, space)
        kinds.update(type(g) for g in child)
        pop[int(rng.integers(len(pop)))] = child
    assert kinds == {DigGene, TapGene}
    lengths = {len(g) for g in pop} | {len(g.points) for p in pop for g in p if isinstance(g, DigGene)}
    assert len(lengths) > 3  # lengths do vary: insert/delete of actions and points happen


def test_the_uniform_sampler_covers_the_whole_genome_space():
    space = plate_space(spouts=SPOUTS)
    rng = np.random.default_rng(3)
    genomes = [random_genome(rng, space) for _ in range(300)]
    for g in genomes:
        assert_valid(g, space)
    points = np.array([p for g in genomes for x in g if isinstance(x, DigGene) for p in x.points])
    w, h = space.size
    # Uniform over the world: each quarter of the world holds about a quarter of the points.
    quarters = np.histogram2d(points[:, 0], points[:, 1], bins=2, range=[[0, w], [0, h]])[0]
    assert np.all(np.abs(quarters / len(points) - 0.25) < 0.05), quarters
    assert {len(g) for g in genomes} == set(range(1, space.max_actions + 1))
    frames = [x.frame for g in genomes for x in g]
    assert min(frames) <= 3 and max(frames) >= space.max_frame - 3


def test_planned_strokes_start_early_and_retiming_reaches_the_latest_start():
    # The default start range of a 1800-frame horizon (1.5 x a 20 s par): any action up to the
    # par time (1200), planned strokes in the first sixth (300).
    assert start_frames(1800) == (1200, 300)
    assert start_frames(2250) == (1500, 375)
    space = SearchSpace.from_level(parse_level(plate_text()), 1200, early_frames=300)
    rng = np.random.default_rng(4)
    planned = [g.frame for _ in range(60) for g in planned_genome(rng, space)]
    assert max(planned) <= 300 and min(planned) <= 5
    genome = planned_genome(rng, space)
    retimed = [retime(rng, genome, space) for _ in range(200)]
    for child in retimed:
        assert_valid(child, space)
        assert sum(a != b for a, b in zip(child, genome)) <= 1  # one action moved, nothing else
        assert [g.points for g in child] == [g.points for g in genome]
    frames = [g.frame for child in retimed for g in child]
    assert max(frames) > 900  # a wait of many seconds: Gaussian frame steps (20 frames) never get there


# Rock (R) with a wall between the pool's floor gap and the drain: the route must go round it.
WALL_ROWS = ["RRRRRRRRRR", "R........R", "RRRR.RRRRR", "R####R###R", "R####R###R", "R#######.R", "RRRRRRRRRR"]


def test_a_route_goes_round_rock_through_dirt_and_distances_follow_it():
    grid = parse_level(plate_text(world={"size": [200, 140], "spacing": 6, "seed": 3},
                                  terrain={"cell_size": 20, "rows": WALL_ROWS})).terrain.grid()
    routes = Routes(grid, 20.0)
    route = routes.route((20, 20, 180, 40), (160, 100, 180, 120))
    assert route is not None
    solid = grid[(route[:, 1] // 20).astype(int), (route[:, 0] // 20).astype(int)] == 2
    assert not solid.any() and tuple(route[-1]) == (170.0, 110.0)
    assert any(y >= 100 for x, y in route[route[:, 0] <= 110])  # under the wall's lower end (x 100-120)
    # Distance to the drain along open ground: round the wall, longer than the straight line.
    d = routes.distance(np.array([[90.0, 70.0]]), (160, 100, 180, 120))
    assert d > 1.3 * math.hypot(160 - 90, 100 - 70) and math.isfinite(d)
    assert simplify(np.array([[0.0, 0.0], [1.0, 0.1], [2.0, 0.0], [2.0, 5.0]]), 0.5).tolist() == \
        [[0.0, 0.0], [2.0, 0.0], [2.0, 5.0]]


def test_extension_carries_a_stroke_on_toward_the_drain():
    space = plate_space()
    rng = np.random.default_rng(0)
    short = (DigGene(5, 12.0, ((100.0, 62.0), (100.0, 66.0))),)
    drain = space.goal_boxes[0]
    grown = [extend(rng, short, space) for _ in range(20)]
    assert all(len(g[0].points) > 2 for g in grown)
    before = space.routes.distance(np.array([short[0].points[-1]]), drain)
    assert all(space.routes.distance(np.array([g[0].points[-1]]), drain) < before for g in grown)


def test_level_text_is_self_contained_with_the_same_terrain():
    from liquidplay.level import default_levels_dir, load_level

    path = default_levels_dir() / "01_first_dig.json"
    level, raw, text = level_text(path)
    assert "image" in raw["terrain"] and "image" not in json.loads(text)["terrain"]
    assert np.array_equal(parse_level(text).terrain.grid(), load_level(path).terrain.grid())


def test_a_no_dig_level_gets_tap_only_genomes_and_a_level_without_taps_refuses_them():
    space = plate_space(spouts=SPOUTS, rules={"allow_digging": False})
    rng = np.random.default_rng(0)
    for _ in range(50):
        g = mutate(rng, random_genome(rng, space), space)
        assert g and all(isinstance(x, TapGene) for x in g)
    with pytest.raises(ValueError, match="no tappable element"):
        SearchSpace.from_level(parse_level(plate_text()), MAX_FRAME, taps=True)


def test_crossover_cuts_at_action_boundaries():
    space = plate_space()
    rng = np.random.default_rng(1)
    a = tuple(random_genome(rng, space) + random_genome(rng, space))[:4]
    b = tuple(random_genome(rng, space) + random_genome(rng, space))[:4]
    assert not set(a) & set(b)
    mixed = 0
    for _ in range(100):
        child = crossover(rng, a, b, space)
        assert all(g in a or g in b for g in child)  # whole actions, never a spliced one
        mixed += any(g in a for g in child) and any(g in b for g in child)
    assert mixed > 30  # it does recombine: most children take actions from both parents


def test_jitter_moves_points_and_frames_within_the_stated_bounds():
    space = plate_space()
    g = (DigGene(30, 12.0, ((100.0, 60.0), (100.0, 80.0))),)
    rng = np.random.default_rng(2)
    shifts, moves = set(), []
    for _ in range(50):
        (j,) = jitter(rng, g, space, px=4.0, frames=3)
        assert abs(j.frame - 30) <= 3
        assert np.all(np.abs(np.subtract(j.points, g[0].points)) <= 4.0 + 0.05)
        shifts.add(j.frame - 30)
        moves.append(np.subtract(j.points, g[0].points))
    # Uniform within the bounds: every frame shift of −3…3 turns up, the points move up to ±4 px.
    assert shifts == set(range(-3, 4))
    moves = np.abs(np.array(moves))
    assert moves.max(axis=(0, 1)).min() > 3.5 and np.median(moves) > 1.0
    assert dig_length(g) == pytest.approx(20.0)


@pytest.mark.parametrize("bad", [{"population": 1}, {"budget": 0}, {"elite": 4}, {"crossover": 1.5},
                                 {"max_seconds": 0}, {"planned": 2.0}, {"restart_after": 0}])
def test_ga_config_refuses_settings_that_cannot_run(bad):
    with pytest.raises(ValueError, match="GAConfig"):
        GAConfig(**dict({"population": 4}, **bad))


def _search(jobs=1, scheduler=None, budget=10, seed=4):
    with Evaluator(plate_text(), MAX_FRAME, None, HORIZON, jobs, scheduler) as ev:
        # Not stopping at the first perfect win, so that several generations are compared.
        config = GAConfig(population=4, budget=budget, seed=seed, stop_when_perfect=False)
        return evolve(ev, plate_space(), config, ducks=1)


@pytest.fixture(scope="module")
def serial():
    return _search()


def test_ga_finds_a_plate_solution_that_wins_when_replayed_like_check(serial, tmp_path):
    assert serial.best_outcome.won and serial.rollouts <= 10 and len(serial.history) >= 3
    space = plate_space()
    solution = to_solution(serial.best, space)
    # The replay `check` does (whole run, no early stop) agrees with the early-stopped rollout.
    game = replay_wins(plate_text(), solution)
    assert game.status == "won" and game.frame == serial.best_outcome.frames
    # Written into a level file, the witness passes `liquidplay check`.
    path = tmp_path / "plate.json"
    path.write_text(plate_text(), encoding="utf-8")
    assert write_solution(path, solution) == path
    report = check_level(str(path), soak_seconds=2.0, no_input_seconds=2.0)
    assert report.solved and report.ok, report.problems
    assert [t for t in tmp_path.iterdir() if t.name.endswith(".tmp")] == []


def test_write_solution_goes_to_the_solution_file_when_the_level_names_one(tmp_path):
    (tmp_path / "plate.solution.json").write_text('{"format": 1, "solution": []}', encoding="utf-8")
    path = tmp_path / "plate.json"
    path.write_text(plate_text(solution_file="plate.solution.json"), encoding="utf-8")
    sol = [{"frame": 5, "dig": {"points": [[100, 70], [100, 75]], "radius": 12}}]
    assert write_solution(path, sol) == tmp_path / "plate.solution.json"
    assert json.loads((tmp_path / "plate.solution.json").read_text())["solution"] == sol
    assert "solution" not in json.loads(path.read_text())


def test_same_seed_gives_the_same_best_on_one_and_two_processes(serial):
    parallel = _search(jobs=2)
    assert parallel.best == serial.best
    assert parallel.history == serial.history and parallel.rollouts == serial.rollouts


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed "
                                      "(the optional 'dask' extra)")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def test_a_dask_local_cluster_gives_the_same_best_as_one_process(serial, cluster):
    on_dask = _search(scheduler=cluster.scheduler_address)
    assert on_dask.best == serial.best and on_dask.history == serial.history


def test_check_on_a_dask_local_cluster_reports_like_a_local_check(serial, cluster, tmp_path):
    path = tmp_path / "plate.json"
    path.write_text(plate_text(solution=to_solution(serial.best, plate_space())), encoding="utf-8")
    (remote,) = check_paths([str(tmp_path)], soak_seconds=2.0, scheduler=cluster.scheduler_address)
    local = check_level(str(path), soak_seconds=2.0)
    assert remote.ok and remote.solved
    assert (remote.time_to_win, remote.stars, remote.delivered) == (local.time_to_win, local.stars, local.delivered)


def test_check_with_an_unreachable_scheduler_is_one_line_and_exit_2(capsys, tmp_path):
    pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    (tmp_path / "plate.json").write_text(plate_text(), encoding="utf-8")
    assert cli.main(["check", str(tmp_path), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("liquidplay check: cannot reach the Dask scheduler") and "\n" not in err


def test_random_search_and_robustness_report_rates_of_real_rollouts(serial):
    space = plate_space()
    with Evaluator(plate_text(), MAX_FRAME, None, HORIZON) as ev:
        rnd = random_search(ev, space, budget=4, seed=0)
        assert rnd.rollouts == 4 and 0 <= rnd.wins <= 4
        # A stroke far beside the plate never wins; the witness under a little jitter mostly does.
        miss = (DigGene(0, 10.0, ((30.0, 130.0), (60.0, 130.0))),)
        assert robustness(ev, miss, space, trials=2, px=5.0, frames=5) == 0.0
        assert robustness(ev, serial.best, space, trials=3, px=2.0, frames=2) > 0.0
        assert ev.rollouts == 4 + 2 + 3


@pytest.mark.parametrize("argv, message", [
    (["--population", "0"], "--population must be at least 2, got 0"),
    (["--population", "-3"], "--population must be at least 2, got -3"),
    (["--generations", "-1"], "--generations must be at least 1, got -1"),
    (["--seconds", "nan"], "--seconds must be a finite number > 0, got nan"),
    (["--seconds", "inf"], "--seconds must be a finite number > 0, got inf"),
    (["--jobs", "0"], "--jobs must be at least 1, got 0"),
    (["--max-frame", "-1"], "--max-frame must be >= 0, got -1"),
    (["--budget", "0"], "--budget must be at least 1, got 0"),
    (["--out", "/nonexistent-folder/report.json"], "--out: no such folder"),
    (["--taps"], "has no tappable element"),
    (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
])
def test_bad_solve_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    if argv[0] == "--scheduler":
        pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    path = tmp_path / "plate.json"
    path.write_text(plate_text(), encoding="utf-8")
    assert cli.main(["solve", str(path), "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("liquidplay solve: ") and message in err and "\n" not in err, err


def test_a_level_that_fails_to_load_is_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "broken.json"
    path.write_text(plate_text(world={"size": [200, 160], "spacing": 99}), encoding="utf-8")
    assert cli.main(["solve", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("liquidplay solve: ") and "spacing" in err and "\n" not in err


def test_solve_command_reports_json_and_writes_a_witness_check_passes(tmp_path, capsys):
    path = tmp_path / "plate.json"
    path.write_text(plate_text(), encoding="utf-8")
    out = tmp_path / "report.json"
    code = cli.main(["solve", str(path), "--quiet", "--json", "--budget", "8", "--population", "4",
                     "--seed", "4", "--jobs", "1", "--seconds", "6", "--robustness", "2", "--trim", "3",
                     "--out", str(out), "--write-solution"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["solved"] and report == json.loads(out.read_text())
    assert report["rollouts"] <= 8 and report["difficulty"]["random_rollouts"] == report["rollouts"]
    # 6 s = 360 frames: actions start up to two thirds of it, planned strokes in the first sixth
    assert (report["max_start_frame"], report["early_start_frame"]) == (240, 60)
    assert report["robustness"]["trials"] == 2 and 0 <= report["robustness"]["success_rate"] <= 1
    assert report["trim_rollouts"] <= 3 and report["dig_px"] <= report["dig_px_untrimmed"]
    assert math.isfinite(report["wall_seconds"])
    assert check_level(str(path), soak_seconds=2.0, no_input_seconds=2.0).ok


class _Terminal:
    def __init__(self, tty):
        self.text, self.tty = "", tty

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_bar_draws_on_a_terminal_only():
    from liquidplay.solve.report import ProgressBar

    term = _Terminal(tty=True)
    bar = ProgressBar(100, stream=term)
    bar.start("GA", 100)
    bar(3, 1234.5, 40)
    bar.finish()
    assert term.text.startswith("\rGA gen   3  best   1234.5  [#########") and "40/100" in term.text
    assert "rollouts/s" in term.text and "ETA" in term.text and term.text.endswith("\n")
    pipe = _Terminal(tty=False)
    bar = ProgressBar(100, stream=pipe)
    bar(3, 1234.5, 40)
    bar.finish()
    quiet = _Terminal(tty=True)
    ProgressBar(100, stream=quiet, enabled=False)(1, 0.0, 1)
    assert pipe.text == "" and quiet.text == ""


def test_a_rollout_where_nothing_moves_any_more_stops_as_settled_before_the_stall():
    from liquidplay.solve.fitness import STALL_SECONDS, rollout

    space = plate_space()
    level = parse_level(plate_text())
    # The pool's water sloshes for about 3 s after its release (99th-percentile speed under
    # SETTLED_SPEED from 2.75 s on), so the stall is set past that.
    stall = 2 * STALL_SECONDS
    idle = rollout(level, [], HORIZON, routes=space.routes, stall_seconds=stall)
    assert idle.stop == "settled" and idle.frames < stall * 60 and not idle.won
    # Fluid in the pool is a plate's thickness from the drain along open ground: 0 < approach < 1.
    assert 0.0 < idle.approach < 1.0


class _HoleLandscape:
    """A stand-in for the rollout evaluator, for tests of the search itself: a genome wins when its
    strokes pass within 2 px of both HOLES (two cuts in a plate that must both open), and the
    closest approach is how near the strokes came to the farther one. Fitness is the real
    :func:`~liquidplay.solve.fitness.score`, so the dig penalties are the solver's. A uniform
    genome wins about 4 % of the time."""

    HOLES = ((50.0, 40.0), (150.0, 120.0))

    def __init__(self, size=(200.0, 160.0)):
        self.size, self.rollouts = size, 0

    def gap(self, genome) -> float:
        """px between the worse-served hole and the nearest stroke, less 2 px (<= 0: both open)."""
        worst = -math.inf
        for hx, hy in self.HOLES:
            best = math.inf
            for g in genome:
                if isinstance(g, DigGene):
                    for (x0, y0), (x1, y1) in zip(g.points, g.points[1:]):
                        dx, dy = x1 - x0, y1 - y0
                        t = min(1.0, max(0.0, ((hx - x0) * dx + (hy - y0) * dy) / (dx * dx + dy * dy or 1.0)))
                        best = min(best, math.hypot(x0 + t * dx - hx, y0 + t * dy - hy) - 2.0)
            worst = max(worst, best)
        return worst

    def map(self, genomes):
        from liquidplay.solve.fitness import Outcome, score

        self.rollouts += len(genomes)
        out = []
        for g in genomes:
            gap = self.gap(g)
            won = gap <= 0.0
            approach = 1.0 / (1.0 + max(gap, 0.0) / 100.0)
            length = dig_length(g)
            fit = score(won, int(won), 100, HORIZON, float(won), approach, 0.0, 0, length, self.size)
            out.append(Outcome("won" if won else "playing", "won" if won else "stalled", 100, int(won),
                               float(won), approach, 0, 0, length, fit))
        return out


def test_once_it_holds_a_win_the_ga_keeps_winning_far_above_random_search():
    # Started from the uniform sampler only (planned = 0), so the wins come from the evolution.
    space = plate_space()
    config = GAConfig(population=12, budget=240, seed=1, planned=0.0, stop_when_perfect=False)
    ga = evolve(_HoleLandscape(), space, config, ducks=1)
    rnd = random_search(_HoleLandscape(), space, 240, seed=1)
    first = next(i for i, w in enumerate(ga.batch_wins) if w)
    after = sum(ga.batch_wins[first + 1:]) / sum(ga.batch_rollouts[first + 1:])
    assert after >= 0.4, (ga.batch_wins, ga.batch_rollouts)
    assert ga.hit_rate >= 5 * rnd.hit_rate > 0, (ga.wins, rnd.wins)
    # Winners are bred for shortness: the best is shorter than the first win (the same run,
    # stopped there: before a win the two runs are the same).
    first_win = evolve(_HoleLandscape(), space, GAConfig(**{**config.__dict__, "stop_when_perfect": True}), ducks=1)
    assert first_win.best_outcome.won and dig_length(ga.best) < dig_length(first_win.best)


def test_trim_shortens_a_winning_witness_and_it_still_wins():
    from liquidplay.solve.trim import shortenings, trim

    space = plate_space()
    # A long stroke through both holes (its middle segments) with tails, and a stray second stroke.
    long = (DigGene(0, 12.0, ((20.0, 20.0), (20.0, 40.0), (50.0, 40.0), (150.0, 120.0), (150.0, 150.0),
                              (180.0, 150.0))),
            DigGene(10, 20.0, ((20.0, 140.0), (180.0, 140.0))))
    for c in shortenings(long):
        assert dig_length(c) < dig_length(long) or len(c) < len(long)
        assert_valid(c, space)
    land = _HoleLandscape()
    (outcome,) = land.map([long])
    assert outcome.won
    result = trim(land, long, outcome, budget=60, batch=8)
    assert result.best_outcome.won and result.rollouts <= 60 and land.rollouts == 1 + result.rollouts
    assert len(result.best) == 1 and result.dig_after < 0.5 * result.dig_before, result.best
    # Deterministic: the same witness gives the same trimmed one.
    assert trim(_HoleLandscape(), long, outcome, budget=60, batch=8).best == result.best
