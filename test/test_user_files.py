"""No file of the user's is ever destroyed (issue 26, item 1).

Every writer of ours -- the recorded bag, ``bag recover``, the plots -- writes under a
temporary name beside its output (``NAME.partial-PID``) and renames it once complete, so a
failure leaves the name as it was.

Cases, each with the test that fails on the code before the fix (``test_`` left out):

- run --record: the bag appears under its name only once complete (it was created empty at the
  start): a_recorded_bag_appears_under_its_name_only_when_complete
- BagWriter likewise: bag_writer_puts_its_bag_in_place_at_close
- (test_bag_integrity) a full disk while recording leaves no bag, said in one line, exit 1; kill -9
  of the run and its writer leaves the partial file beside the bag's name
"""

from robot_control.bag import BagWriter, read_bag
from robot_control.runner import run
from robot_control.scenario import load_scenario

from conftest import CONFIG

STEP = CONFIG / 'single_link_step.yaml'


def _only(tmp_path, *names) -> None:
    """The folder holds exactly ``names`` (no partial file, no half output)."""
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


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
