"""Every example runs headless for a few frames, and does what its docstring says it shows."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def load(name):
    """Import an example as a module (its physics builders need no window)."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_there_are_three_examples():
    assert {p.stem for p in SCRIPTS} >= {"bucket", "water_wheel", "fish_tank"}


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_runs_headless_and_saves_its_last_frame(script, tmp_path):
    out = tmp_path / f"{script.stem}.png"
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    proc = subprocess.run([sys.executable, str(script), "--frames", "5", "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.exists() and out.stat().st_size > 1000
    assert proc.stdout.splitlines()[-1].startswith("5 frames: ")  # the run says how it ended
    doc = script.read_text().split('"""')[1]
    assert "Controls" in doc and "--frames" in doc


def test_bucket_carries_water_out_of_the_tank():
    ex = load("bucket")
    space, bucket, fluid, world = ex.build()
    for frame in range(200):  # into the water, then up again (the scripted path)
        target, tilt = ex.scripted_target(frame)
        ex.drive_bucket(bucket, target, tilt)
        world.step(ex.FRAME)
    rim = ex.TANK[1] - 60.0  # top of the tank's walls
    assert bucket.position.y + ex.BUCKET_SIZE[1] / 2 < rim  # the whole bucket is out
    carried = ex.water_in_bucket(bucket, fluid.positions)
    assert carried > 50
    # The carried particles are really up there, not counted by a wrong transform.
    assert np.count_nonzero(fluid.positions[:, 1] < rim) >= 0.8 * carried


def test_water_wheel_is_turned_by_the_spout_and_drives_the_cog():
    ex = load("water_wheel")
    space, wheel, cog, fluid, spout, world = ex.build()
    for _ in range(150):
        world.step(ex.FRAME)
    # Water falls on the paddles left of the axle: they go down, i.e. anticlockwise on a y-down
    # screen, which is a negative angular velocity in pymunk.
    assert wheel.angular_velocity < -0.3
    assert cog.angular_velocity == pytest.approx(-ex.GEAR_RATIO * wheel.angular_velocity, rel=0.05)
    # Control: without the spout the wheel barely moves (only the cog's crank weighs on it).
    space2, wheel2, _, _, spout2, world2 = ex.build()
    spout2.enabled = False
    for _ in range(150):
        world2.step(ex.FRAME)
    assert abs(wheel2.angular_velocity) < 0.1 * abs(wheel.angular_velocity)


def test_fish_stay_in_the_water_of_the_tank():
    ex = load("fish_tank")
    space, fluid, flock, fields, world = ex.build()
    for _ in range(90):
        world.step(ex.FRAME)
    x0, y0, x1, y1 = ex.TANK
    p = flock.positions
    assert flock.count == ex.FISH and not flock.stranded.any()
    assert np.all((p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1))
    assert np.mean(flock.in_water) > 0.9
