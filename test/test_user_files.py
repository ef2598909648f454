"""No file of the user's is ever destroyed (issue 26, item 1).

Every writer of ours -- the recorded bag, ``bag recover``, the plots -- writes under a
temporary name beside its output (``NAME.partial-PID``) and renames it once complete, so a
failure leaves the name as it was; an output is refused when it is an input, by identity
(device and inode: hard and symbolic links too), and ``bag recover`` refuses an existing
output unless ``--force`` and an input that is not MCAP.

Cases, each with the test that fails on the code before the fix (``test_`` left out):

- bag recover onto an existing file, a parameter file included:
  recover_refuses_an_existing_output_unless_forced
- bag recover DIR DIR/x_0.mcap, an output inside DIR, a hard or symbolic link to the input:
  recover_never_writes_over_the_bag_it_reads
- bag recover of a missing bag (it left a 50-byte output):
  recover_of_a_missing_bag_leaves_no_output
- bag recover of a text or an empty file (exit 0, an empty bag):
  recover_refuses_an_input_that_is_not_mcap
- bag recover failing half-way (a full disk): a_recovery_that_fails_leaves_no_partial_output
- run --record or --plot to a hard link of the config (the symbolic link was refused already):
  run_compares_its_outputs_with_the_config_by_identity
- run --plot, plot --output, plan --plot on a full disk: a_full_disk_leaves_no_partial_image
- a plot through a symbolic link to /dev/full: a_plot_to_a_full_device_is_one_line
- run --record: the bag appears under its name only once complete (it was created empty at the
  start): a_recorded_bag_appears_under_its_name_only_when_complete
- BagWriter likewise: bag_writer_puts_its_bag_in_place_at_close
- (test_bag_integrity) a full disk while recording leaves no bag, said in one line, exit 1; kill -9
  of the run and its writer leaves the partial file beside the bag's name
"""

import errno
import os
import subprocess
import sys

import pytest

from robot_control.bag import BagWriter, read_bag
from robot_control.cli import main
from robot_control.runner import run
from robot_control.scenario import load_scenario

from conftest import CONFIG, DATA, REPO, cli_error

STEP = CONFIG / 'single_link_step.yaml'
GOLDEN = DATA / 'golden_pid_step.mcap'


def _only(tmp_path, *names) -> None:
    """The folder holds exactly ``names`` (no partial file, no half output)."""
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def test_recover_refuses_an_existing_output_unless_forced(tmp_path, capsys):
    params = tmp_path / 'params.yaml'
    params.write_text(STEP.read_text())
    line = cli_error(capsys, ['bag', 'recover', str(GOLDEN), str(params)])
    assert line == (f'robot-control: error: {params}: exists; give another name (or --force '
                    'to replace it)')
    assert params.read_text() == STEP.read_text()
    assert main(['bag', 'recover', str(GOLDEN), str(params), '--force']) == 0
    assert read_bag(params).summary
    _only(tmp_path, 'params.yaml')


def test_recover_never_writes_over_the_bag_it_reads(tmp_path, capsys):
    folder = tmp_path / 'rosbag'
    folder.mkdir()
    own = folder / 'x_0.mcap'
    own.write_bytes(GOLDEN.read_bytes())
    hard, soft = tmp_path / 'hard.mcap', tmp_path / 'soft.mcap'
    os.link(own, hard)
    soft.symlink_to(own)
    for source, target in ((folder, own), (own, hard), (own, soft), (soft, own),
                           (hard, own)):
        line = cli_error(capsys, ['bag', 'recover', str(source), str(target), '--force'])
        assert line.endswith('is the bag to recover; an input is never overwritten'), line
    line = cli_error(capsys, ['bag', 'recover', str(folder), str(folder / 'new.mcap')])
    assert 'is inside the bag directory' in line
    assert own.read_bytes() == GOLDEN.read_bytes()
    assert sorted(p.name for p in folder.iterdir()) == ['x_0.mcap']


def test_recover_of_a_missing_bag_leaves_no_output(tmp_path, capsys):
    line = cli_error(capsys, ['bag', 'recover', str(tmp_path / 'absent.mcap'),
                              str(tmp_path / 'out.mcap')])
    assert line.endswith('absent.mcap: no such bag')
    _only(tmp_path)


@pytest.mark.parametrize('content, said', [
    (b'', 'empty (0 bytes): not an MCAP bag'),
    (b'sim_bridge:\n  ros__parameters: {}\n',
     'not an MCAP file (it does not start with the MCAP magic bytes)')])
def test_recover_refuses_an_input_that_is_not_mcap(tmp_path, capsys, content, said):
    source = tmp_path / 'in.mcap'
    source.write_bytes(content)
    assert cli_error(capsys, ['bag', 'recover', str(source),
                              str(tmp_path / 'out.mcap')]).endswith(said)
    _only(tmp_path, 'in.mcap')


def test_a_recovery_that_fails_leaves_no_partial_output(tmp_path, capsys, monkeypatch):
    from mcap.writer import Writer
    target = tmp_path / 'out.mcap'
    target.write_bytes(b"the user's")

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(Writer, 'finish', full)
    line = cli_error(capsys, ['bag', 'recover', str(GOLDEN), str(target), '--force'], code=1)
    assert line == f'robot-control: error: {target}: No space left on device'
    assert target.read_bytes() == b"the user's"  # as it was
    _only(tmp_path, 'out.mcap')


@pytest.mark.parametrize('link', ['hard', 'symbolic'])
@pytest.mark.parametrize('option, name', [('--record', 'link.mcap'), ('--plot', 'link.png')])
def test_run_compares_its_outputs_with_the_config_by_identity(tmp_path, capsys, link, option,
                                                              name):
    config = tmp_path / 'config.yaml'
    config.write_text(STEP.read_text())
    alias = tmp_path / name
    if link == 'hard':
        os.link(config, alias)
    else:
        alias.symlink_to(config)
    line = cli_error(capsys, ['run', str(config), option, str(alias), '--duration', '0.1'])
    assert line == (f'robot-control: error: {option} {alias}: is the parameter file; an input '
                    'is never overwritten')
    assert config.read_text() == STEP.read_text()


def _full_savefig(self, fname, *args, **kwargs):
    """Figure.savefig on a disk that fills up half-way through the image."""
    with open(fname, 'wb') as stream:
        stream.write(b'\x89PNG\r\n')
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize('command', ['run', 'plot', 'plan'])
def test_a_full_disk_leaves_no_partial_image(tmp_path, capsys, monkeypatch, command):
    from matplotlib.figure import Figure
    monkeypatch.setattr(Figure, 'savefig', _full_savefig)
    image = tmp_path / 'x.png'
    argv = {'run': ['run', str(STEP), '--duration', '0.2', '--plot', str(image)],
            'plot': ['plot', str(GOLDEN), '--output', str(image)],
            'plan': ['plan', str(CONFIG / 'two_link_planned.yaml'), '--plot', str(image)]}
    line = cli_error(capsys, argv[command], code=1)
    assert line == f'robot-control: error: {image}: No space left on device'
    _only(tmp_path)


def test_a_plot_to_a_full_device_is_one_line(tmp_path):
    """A symbolic link to /dev/full: written as it is (no rename onto a device), ENOSPC."""
    image = tmp_path / 'full.png'
    image.symlink_to('/dev/full')
    result = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'plot', str(GOLDEN),
                             '--output', str(image)], cwd=REPO, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 1
    assert result.stderr == f'robot-control: error: {image}: No space left on device\n'
    assert image.is_symlink() and os.path.realpath(image) == '/dev/full'
    _only(tmp_path, 'full.png')


def test_a_recorded_bag_appears_under_its_name_only_when_complete(tmp_path):
    bag = tmp_path / 'run.mcap'
    seen = []

    def look(plant, controller, k) -> None:  # noqa: ARG001
        if k == 400:  # a chunk (250 ticks) handed over: in the partial file, if anywhere
            seen.append(sorted(p.name for p in tmp_path.iterdir()))
    log = run(load_scenario(STEP), 0.5, record=bag, on_tick=look)
    [names] = seen
    assert all(name.startswith('run.mcap.partial-') for name in names), names
    _only(tmp_path, 'run.mcap')
    contents = read_bag(bag)
    assert contents.summary and len(contents.topic('/joint_states')) == log.ticks == 500


def test_bag_writer_puts_its_bag_in_place_at_close(tmp_path):
    from robot_control import messages as msgs
    path = tmp_path / 'written.mcap'
    path.write_bytes(b'before')
    with BagWriter(path) as writer:
        writer.add_topic('/a', msgs.JOINT_STATE)
        writer.write('/a', msgs.voltages(0.0, ('j',), [0.0], '/c'), 0)
        assert path.read_bytes() == b'before'  # the old file, whole, until the new one is
    assert read_bag(path).summary
    _only(tmp_path, 'written.mcap')
