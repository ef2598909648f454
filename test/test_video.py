"""A video of a run, rendered offscreen by MuJoCo from a bag: the frames show the arm, the wall
and the wrench, and they move. Skipped, with what to install, where no OpenGL renders."""

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import CONFIG
from robot_control.runner import run
from robot_control.scenario import load_scenario
from robot_control.video import INSTALL_HINT, frame_times, gl_backend

pytestmark = pytest.mark.gl
WALL = CONFIG / 'two_link_wall.yaml'


@pytest.fixture(scope='module')
def backend():
    chosen = gl_backend()
    if chosen is None:
        pytest.skip(INSTALL_HINT)
    return chosen


@pytest.fixture(scope='module')
def wall_bag(tmp_path_factory):
    """0.3 s of the two-link wall scenario (the step starts at 0.1 s)."""
    bag = tmp_path_factory.mktemp('video') / 'wall.mcap'
    run(load_scenario(WALL), 0.3, record=bag)
    return bag


def video(*args, gl=None):
    environment = dict(os.environ)
    if gl is not None:
        environment['MUJOCO_GL'] = gl
    return subprocess.run([sys.executable, '-m', 'robot_control.cli', 'video', *map(str, args)],
                          capture_output=True, text=True, env=environment)


def background_fraction(frame: np.ndarray, background: np.ndarray) -> float:
    """The fraction of pixels far from the backdrop's colour (MP4's noise is a few levels)."""
    return float((np.abs(frame.astype(int) - background).max(axis=2) > 30).mean())


def test_the_wall_run_renders_the_arm_moving(backend, wall_bag, tmp_path):
    import imageio.v2 as imageio
    output = tmp_path / 'wall.mp4'
    result = video(wall_bag, '-o', output, '--params', WALL, '--size', '320x240', gl=backend)
    assert result.returncode == 0, result.stderr
    assert 'frames of two_link_arm' in result.stdout and 'environment: wall' in result.stdout
    with imageio.get_reader(str(output), 'ffmpeg') as reader:
        assert reader.get_meta_data()['fps'] == 30
        frames = [np.asarray(frame) for frame in reader]
    assert len(frames) == 9  # t = 0, 1/30, ..., 8/30 of the ticks 0 .. 0.299 s
    assert frames[0].shape == (240, 320, 3)
    background = frames[0][2, 2].astype(int)  # a corner: the backdrop
    assert background.min() > 200  # the light backdrop, not a black image
    for frame in frames:
        drawn = background_fraction(frame, background)
        assert 0.02 < drawn < 0.6, drawn  # the arm and the wall, not all backdrop
        grey = frame.astype(int)
        arm = ((np.ptp(grey, axis=2) < 16) & (grey.max(axis=2) < 150)).mean()
        assert arm > 0.003, arm  # the grey links (the MJCF's colour, lit)
    # it moves: the step at 0.1 s takes the tool to the wall (gravity sags it before)
    change = [float((np.abs(a.astype(int) - b).max(axis=2) > 40).mean())
              for a, b in zip(frames, frames[1:])]
    assert all(c > 0.001 for c in change[3:6]), change
    assert background_fraction(frames[-1], frames[0].astype(int)) > 0.01


def test_a_still_shows_the_wrench_arrow_at_the_wall(backend, wall_bag, tmp_path):
    still = tmp_path / 'pushing.png'
    result = video(wall_bag, '-o', still, '--params', WALL, '--at', 0.29, '--size', '320x240',
                   gl=backend)
    assert result.returncode == 0, result.stderr
    assert 'a still of two_link_arm at t = 0.290 s' in result.stdout  # (F_e ~ 20 N by then)
    from PIL import Image
    image = np.asarray(Image.open(still)).astype(int)
    red = (image[..., 0] > 150) & (image[..., 1] < 90) & (image[..., 2] < 90)
    assert red.mean() > 1e-4  # the arrow of the force on the wall


def test_run_video_renders_the_run_it_ran_without_a_bag(backend, wall_bag, tmp_path):
    """``robot-control run --video``: the frames of the run's own log are the frames
    ``robot-control video`` draws from the same run's bag."""
    import imageio.v2 as imageio
    environment = dict(os.environ, MUJOCO_GL=backend)
    ran = tmp_path / 'ran.gif'
    result = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'run', str(WALL),
                             '--duration', '0.3', '--video', str(ran)], capture_output=True,
                            text=True, env=environment)
    assert result.returncode == 0, result.stderr
    assert 'video: ' in result.stdout and '9 frames of two_link_arm' in result.stdout
    from_bag = tmp_path / 'bag.gif'
    assert video(wall_bag, '-o', from_bag, '--params', WALL, gl=backend).returncode == 0
    ours, theirs = (np.array(imageio.mimread(str(p))) for p in (ran, from_bag))
    assert ours.shape == theirs.shape and ours.shape[0] == 9
    assert np.array_equal(ours, theirs)


def test_without_opengl_one_line_says_what_to_install(wall_bag, tmp_path):
    if os.environ.get('DISPLAY'):
        pytest.skip('a display is present: GLFW may render')
    environment = dict(os.environ, MUJOCO_GL='glfw')  # no display: GLFW cannot
    result = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'video', str(wall_bag),
                             '-o', str(tmp_path / 'run.gif')], capture_output=True, text=True,
                            env=environment)
    assert result.returncode == 2
    assert result.stderr.strip().count('\n') == 0, result.stderr
    assert 'MUJOCO_GL=glfw cannot render here (FatalError); no OpenGL for offscreen rendering' \
        in result.stderr and 'libosmesa6' in result.stderr
    assert not (tmp_path / 'run.gif').exists()


def test_frames_come_every_thirtieth_of_a_second_of_sim_time():
    times = frame_times(np.arange(0.0, 1.0005, 0.001))
    assert len(times) == 31 and times[1] == pytest.approx(1 / 30) and times[-1] == 1.0
    assert len(frame_times(np.array([0.5]))) == 1


def test_a_bag_without_its_scenario_finds_the_robot_by_its_joints():
    from robot_control.errors import ConfigError
    from robot_control.video import robot_of_joints
    assert robot_of_joints(('joint1', 'joint2')) == 'two_link_arm'
    assert robot_of_joints(('joint1_motor', 'joint1')) == 'flexible_joint'
    with pytest.raises(ConfigError, match='no robot has the joints a, b of the bag: give its '
                       'scenario with --params'):
        robot_of_joints(('a', 'b'))


def test_a_gif_holds_every_frame_at_about_30_per_second(tmp_path):
    from PIL import Image

    from robot_control.video import write_frames
    frames = [np.full((32, 48, 3), 40 * k, dtype=np.uint8) for k in range(4)]
    write_frames(frames, tmp_path / 'run.gif')
    with Image.open(tmp_path / 'run.gif') as gif:
        assert gif.n_frames == 4 and gif.size == (48, 32)
        assert gif.info['duration'] in (30, 33, 40)  # (GIF counts hundredths of a second)
