"""The package as a user meets it: imports, the console script, exit codes."""

import subprocess
import sys

import pytest

from liquidplay.cli import main


def test_core_imports_without_pygame():
    # A blocked pygame import raises ImportError: nothing in the core may need it.
    code = ("import sys; sys.modules['pygame'] = None\n"
            "import liquidplay, liquidplay.check, liquidplay.bench, liquidplay.world\n"
            "print(len(liquidplay.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) > 10


def test_view_and_progress_import_without_pygame():
    # The world-to-screen mapping and the save data are plain data: no pygame needed.
    code = ("import sys; sys.modules['pygame'] = None\n"
            "from liquidplay.render.view import View\n"
            "from liquidplay.render import View as V2\n"
            "from liquidplay.progress import Progress\n"
            "import liquidplay.render\n"
            "try:\n"
            "    liquidplay.render.draw_fluid\n"
            "except ImportError:\n"
            "    print('drawing needs pygame')\n"
            "print(V2 is View, Progress.__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["drawing", "needs", "pygame", "True", "Progress"]


def test_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for command in ("bench", "check"):
        assert command in text


def test_check_missing_file_is_a_usage_error(capsys):
    assert main(["check", "no/such/level.json"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_check_invalid_level_fails_with_its_json_path(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": 1, "world": {"size": [800, NaN]}}')
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    # A file that does not load is an error line naming the file and the JSON path, not a row.
    assert "error: " in out and "bad.json" in out and "$.world.size[1]" in out


def test_check_a_valid_level_passes_and_reports_json(tmp_path, capsys):
    import json

    from tests.test_game import small_level

    path = tmp_path / "small.json"
    path.write_text(json.dumps(small_level()))
    assert main(["check", str(path), "--json", "--soak", "5"]) == 0
    report = json.loads(capsys.readouterr().out)
    level = report["levels"][0]
    assert level["ok"] and level["solved"] and level["hash_equal"] and level["stars"] == 1
    assert level["no_input"] == "still playing"  # 20 s without input: not won, not yet out of time


def test_bench_scripts_ship_inside_the_package():
    # pyproject installs benchmarks/ as liquidplay.benchmarks, so a plain install runs every
    # `liquidplay bench --suite` (the check below holds in a checkout and in an install).
    from pathlib import Path

    tomllib = pytest.importorskip("tomllib", reason="tomllib (reading pyproject.toml) is Python ≥ 3.11")

    from liquidplay.bench import benchmarks_dir

    for name in ("coupling", "behaviours", "flock", "terrain", "render", "solve"):
        assert (benchmarks_dir() / f"bench_{name}.py").is_file(), name
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    config = tomllib.loads(pyproject.read_text("utf-8"))["tool"]["setuptools"]
    assert "liquidplay.benchmarks" in config["packages"]
    assert config["package-dir"]["liquidplay.benchmarks"] == "benchmarks"
    assert "*.py" in config["package-data"]["liquidplay.benchmarks"]
