"""The command line on bad arguments, closed pipes and Ctrl-C: one-line errors and exit 2, quiet
exits, 130 on interrupt without a traceback; progress on stderr only; check --quick; why a
recorded solution fails; load errors as errors, not table rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from liquidplay import cli
from liquidplay.check import check_level

ROOT = Path(__file__).resolve().parents[1]
LEVEL = str(ROOT / "levels" / "01_first_dig.json")
ROWS_LEVEL = ROOT / "tests" / "data" / "rows_level.json"  # level 1 in rows: copies need no image


@pytest.mark.parametrize("argv", [
    ["check", "--jobs", str(10 ** 20), LEVEL],
    ["check", "--jobs", "0", LEVEL],
    ["check", "--soak", "nan", LEVEL],
    ["check", "--soak", "-1", LEVEL],
    ["render", LEVEL, "--time", "inf", "--out", "x.png"],
    ["render", LEVEL, "--out", "/no/such/folder/x.png"],
    ["render", "/no/such/level.json", "--out", "x.png"],
    ["play", "/no/such/level.json", "--frames", "1"],
    ["bench", "--json", "/no/such/folder/x.json"],
    ["edit", "/no/such/folder/x.json"],
    ["edit", str(ROOT / "levels")],
])
def test_bad_arguments_exit_2_with_a_one_line_error(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's own type errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "Traceback" not in "\n".join(err)
    assert err[-1].startswith("liquidplay ")


def test_render_gif_without_pillow_fails_before_simulating(monkeypatch, tmp_path, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "PIL" else real(name, *a))
    t0 = time.perf_counter()
    code = cli.main(["render", LEVEL, "--solution", "--out", str(tmp_path / "x.gif")])
    assert code == 2
    assert time.perf_counter() - t0 < 5  # the solution run alone takes longer
    assert "Pillow" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


def test_load_error_is_an_error_line_not_a_table_row(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": 1, "world": {"size": [800, NaN]}}')
    assert cli.main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "0/0" not in out and "result" not in out  # no table row, no table
    lines = [ln for ln in out.splitlines() if "NaN" in ln]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert lines[0].count(str(bad)) == 1  # the file is named once


def test_failed_solution_says_why(tmp_path):
    level = json.loads(ROWS_LEVEL.read_text("utf-8"))
    level.pop("solution_file", None)
    level["solution"] = [{"frame": 1, "tap": [10, 10]}]  # does nothing
    path = tmp_path / "unsolved.json"
    path.write_text(json.dumps(level))
    report = check_level(str(path), quick=True)
    why = [p for p in report.problems if p.startswith("solution does not win")]
    assert why, report.problems
    assert "delivered drain 0/" in why[0]


def test_missing_solution_points_to_the_ways_to_add_one(tmp_path):
    level = json.loads(ROWS_LEVEL.read_text("utf-8"))
    level.pop("solution_file", None)
    level.pop("solution", None)
    path = tmp_path / "nosolution.json"
    path.write_text(json.dumps(level))
    problems = check_level(str(path), quick=True).problems
    assert any("solution_file" in p and "--write-solution" in p for p in problems)


def _cli(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT), SDL_VIDEODRIVER="dummy")
    return subprocess.Popen([sys.executable, "-m", "liquidplay", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, start_new_session=True, **kw)


def test_quick_check_with_progress_keeps_json_clean():
    p = _cli("check", "--quick", "--json", "--progress", LEVEL)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()[-2000:]
    report = json.loads(out)  # stdout is pure JSON
    assert report["levels"][0]["soak_seconds"] == 0
    stages = err.decode()
    assert "no input" in stages and "solution" in stages and "soak" not in stages


def test_closed_stdout_ends_quietly():
    p = _cli("check", "--help")
    p.stdout.close()  # the reader went away before the command wrote
    _, err = p.communicate(timeout=120)
    assert b"Traceback" not in err and b"BrokenPipe" not in err
    assert p.returncode in (0, cli.BROKEN_PIPE)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_exits_130_without_a_traceback(jobs):
    folder = ROOT / "levels"
    p = _cli("check", "--progress", "--jobs", jobs, str(folder))
    # Wait until a level's solution run starts (one job) or a level is done (two): imports are
    # done and the compiled loops loaded (a first compile after an edit can take a minute).
    while True:
        line = p.stderr.readline()
        if not line or b"solution" in line or b": ok" in line or b": FAIL" in line:
            break
    time.sleep(1)
    t0 = time.perf_counter()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    elapsed = time.perf_counter() - t0
    assert p.returncode == 130, err.decode()[-2000:]
    assert b"Traceback" not in err
    assert elapsed < 5  # measured ~0.05 s; generous for a busy machine


def test_a_ctrl_c_that_comes_back_as_a_systemerror_still_interrupts_the_check(monkeypatch, tmp_path):
    """A KeyboardInterrupt raised while a C function returns (numpy, numba, cffi) reaches Python
    as "SystemError: ... returned a result with an exception set", caused by it: the check must
    stop (KeyboardInterrupt), not report the level as crashed and carry on."""
    import liquidplay.check as check

    def interrupted_in_c(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<built-in function> returned a result with an exception set") from exc

    def plain_crash(*args, **kwargs):
        raise ValueError("a real crash")

    level = str(ROOT / "levels" / "01_first_dig.json")
    monkeypatch.setattr(check, "_run_checks", interrupted_in_c)
    with pytest.raises(KeyboardInterrupt):
        check.check_level(level)
    monkeypatch.setattr(check, "_run_checks", plain_crash)
    report = check.check_level(level)
    assert not report.ok and report.problems == ["crashed: ValueError: a real crash"]


def _typo_level(tmp_path) -> Path:
    """Level 1 (in rows) with the key ``pools`` misspelt ``pool``."""
    level = json.loads(ROWS_LEVEL.read_text("utf-8"))
    level["pool"] = level.pop("pools")
    path = tmp_path / "typo.json"
    path.write_text(json.dumps(level))
    return path


@pytest.mark.parametrize("argv", [["edit"], ["play", "--frames", "1"]])
def test_a_level_that_does_not_load_is_one_line_on_stderr(argv, tmp_path, capsys):
    path = _typo_level(tmp_path)
    assert cli.main([argv[0], str(path), *argv[1:]]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith(f"liquidplay {argv[0]}: ") and "$.pool" in lines[0] and "'pools'" in lines[0]


def _no_display_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    env["PYTHONPATH"] = str(ROOT)
    return env


@pytest.mark.parametrize("command", ["play", "edit"])
def test_a_window_without_a_display_is_refused_not_run_invisibly(command, tmp_path):
    env = _no_display_env()
    probe = subprocess.run([sys.executable, "-c", "import pygame; pygame.display.init(); "
                            "print(pygame.display.get_driver())"], env=env, capture_output=True,
                           text=True, timeout=120)
    driver = probe.stdout.strip().splitlines()[-1] if probe.stdout.strip() else ""  # after pygame's banner
    if probe.returncode == 0 and driver not in cli.HEADLESS_DRIVERS:
        pytest.skip(f"SDL finds a display here without DISPLAY ({driver!r})")
    env["LIQUIDPLAY_DATA_DIR"] = str(tmp_path)
    # Without the check the game runs on SDL's offscreen driver until killed: the timeout fails it.
    proc = subprocess.run([sys.executable, "-m", "liquidplay", command, LEVEL], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"liquidplay {command}: needs a window")
    assert ("--frames" in lines[0]) == (command == "play") and "liquidplay render" in lines[0]
    assert proc.stdout == ""


def test_render_prints_only_its_summary_on_stdout(tmp_path):
    out = tmp_path / "x.png"
    env = dict(os.environ, PYTHONPATH=str(ROOT), SDL_VIDEODRIVER="dummy")
    env.pop("PYGAME_HIDE_SUPPORT_PROMPT", None)
    proc = subprocess.run([sys.executable, "-m", "liquidplay", "render", LEVEL, "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.splitlines() == [f"{out}: 0 frames, 0.00 s, playing, 0 ducks"]
    assert out.stat().st_size > 1000


def test_bench_help_names_every_suite():
    from liquidplay import bench

    assert set(cli.BENCH_SUITES) == set(bench.SUITES)
    help_text = " ".join(cli.build_parser()._subparsers._group_actions[0].choices["bench"].format_help().split())
    assert all(name in help_text for name in bench.SUITES)


def test_a_json_syntax_error_shows_where_it_is(tmp_path, capsys):
    text = ROWS_LEVEL.read_text("utf-8")
    key = '"format": 1,'
    assert key in text
    path = tmp_path / "comma.json"
    path.write_text(text.replace(key, '"format": 1', 1))  # the comma after it forgotten
    assert cli.main(["check", "--quick", str(path)]) == 1
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("error: ")]
    assert len(line) == 1 and "expected valid JSON" in line[0]
    row = next(i for i, ln in enumerate(text.splitlines(), 1) if key in ln)
    assert f"<line {row + 1} column" in line[0]  # json finds it where the next key starts
    hint = line[0].split("hint: ", 1)[1]
    # ... and the excerpt shows the end of the line before, where the comma is missing.
    assert hint.startswith("Expecting ',' delimiter: ") and '"format": 1 ⏎ ^"name"' in hint
    empty = tmp_path / "empty.json"
    empty.write_text("\n")
    assert cli.main(["check", "--quick", str(empty)]) == 1
    assert "hint: the file is empty" in capsys.readouterr().out


def test_render_solution_of_a_level_without_one_is_refused(tmp_path, capsys):
    level = json.loads(ROWS_LEVEL.read_text("utf-8"))
    level.pop("solution", None)
    level.pop("solution_file", None)
    path = tmp_path / "nosolution.json"
    path.write_text(json.dumps(level))
    assert cli.main(["render", str(path), "--solution", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("liquidplay render: ") and "no recorded solution" in err[0]
    assert not (tmp_path / "x.png").exists()


def test_version(capsys):
    from liquidplay import __version__

    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"liquidplay {__version__}"


def test_the_editor_opens_with_its_keys_on_the_message_line(tmp_path):
    """A new user sees the main keys without reading the source: the message line under the map
    lists them (within the 150 characters it draws) until an action replaces it."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from liquidplay.editor.app import KEYS_HINT, Editor

    editor = Editor(tmp_path / "new.json")
    assert editor.message == KEYS_HINT and len(KEYS_HINT) <= 150
    for key in ("F5", "Ctrl+S", "V validate", "Ctrl+Z"):
        assert key in editor.message
