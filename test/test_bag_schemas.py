"""The bag schemas of the package's own message types are the Jazzy type store's, generated
into ``robot_control/jazzy_definitions.py`` so a recorded run does not import the store."""

from pathlib import Path

from robot_control import bag, messages
from robot_control.jazzy_definitions import DEFINITIONS


def test_the_generated_definitions_are_the_type_stores():
    path = Path(bag.__file__).with_name('jazzy_definitions.py')
    assert path.read_text() == bag.definitions_module(), (
        'regenerate: python -c "from robot_control.bag import definitions_module as d; '
        f"open('{path}', 'w').write(d())\"")
    for msgtype, text in DEFINITIONS.items():
        assert text == bag.store_definition(msgtype)
        assert bag.message_definition(msgtype) == text


def test_every_type_the_package_writes_is_generated_and_others_come_from_the_store():
    assert set(DEFINITIONS) == {messages.JOINT_STATE, messages.WRENCH_STAMPED,
                                messages.JOINT_TRAJECTORY}
    clock = bag.message_definition('rosgraph_msgs/msg/Clock')
    assert clock == bag.store_definition('rosgraph_msgs/msg/Clock')
    assert clock.startswith('builtin_interfaces/Time clock')
