"""What a bag must hold to open as a scene (DESIGN.md, the ROS conventions), read with an
independent reader (rosbags' AnyReader: an MCAP file or the directory rosbag2 writes).

``check_scene_bag``: the URDF on /robot_description parses (Pinocchio's URDF reader) and is
the one the plant generates for the scenario; the plant description is ours; every frame a
transform names is a URDF link; /tf has one message per tick, every transform stamped with the
tick's sim time (the joint_states stamps); /tf_static, the environment's markers and, on
robots with the F/T sensor, one wrench arrow per tick in its frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pinocchio as pin

from robot_control import messages as msgs


def read_topics(bag: Path, topics: set[str]) -> dict[str, list[Any]]:
    """Every message of ``topics``, decoded, in the bag's order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out: dict[str, list[Any]] = {topic: [] for topic in topics}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for connection, _, raw in reader.messages(connections=connections):
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    return out


def _ns(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def check_scene_bag(bag: Path, config: Path) -> dict[str, list[Any]]:
    """Assert the conventions on ``bag`` recorded from scenario ``config``; its messages."""
    from robot_control.model import description_from_json
    from robot_control.scenario import load_scenario
    from sim_bridge.plant import Plant
    scenario = load_scenario(config)
    plant = Plant(scenario.sim)
    topics = {msgs.TOPIC_ROBOT_DESCRIPTION, msgs.TOPIC_PLANT_DESCRIPTION, msgs.TOPIC_TF,
              msgs.TOPIC_TF_STATIC, msgs.TOPIC_ENVIRONMENT, msgs.TOPIC_JOINT_STATES,
              msgs.TOPIC_WRENCH_MARKER}
    found = read_topics(bag, topics)
    descriptions = found[msgs.TOPIC_ROBOT_DESCRIPTION]
    assert descriptions, 'no /robot_description'
    urdf = descriptions[-1].data
    assert urdf == plant.announcements()[msgs.TOPIC_ROBOT_DESCRIPTION][1]['data']
    model = pin.buildModelFromXML(urdf)
    links = {frame.name for frame in model.frames if frame.type == pin.FrameType.BODY} | \
        {'world'}
    plant_descriptions = found[msgs.TOPIC_PLANT_DESCRIPTION]
    assert plant_descriptions, f'no {msgs.TOPIC_PLANT_DESCRIPTION}'
    assert description_from_json(plant_descriptions[-1].data) == plant.description
    statics = found[msgs.TOPIC_TF_STATIC]
    assert statics, 'no /tf_static'
    named = {(t.header.frame_id, t.child_frame_id) for m in statics for t in m.transforms}
    assert named == {(s.parent, s.child) for s in plant.frames.static}
    tf = found[msgs.TOPIC_TF]
    assert tf, 'no /tf'
    # (a recorder stopped while the graph ran may hold one of the last tick's messages: the
    # ticks compared end at the last one every per-tick topic compared here has)
    arrows = found[msgs.TOPIC_WRENCH_MARKER]
    ends = [max(_ns(m.header.stamp) for m in found[msgs.TOPIC_JOINT_STATES]),
            max(_ns(m.transforms[0].header.stamp) for m in tf)]
    if plant.description.has_ft_sensor and arrows:
        ends.append(max(_ns(m.header.stamp) for m in arrows))
    last = min(ends)
    ticks = [_ns(m.header.stamp) for m in found[msgs.TOPIC_JOINT_STATES]
             if _ns(m.header.stamp) <= last]
    assert sorted({_ns(t.header.stamp) for m in tf for t in m.transforms
                   if _ns(t.header.stamp) <= last}) == sorted(set(ticks))
    for message in tf:  # one stamp per message: the tick's
        assert len({_ns(t.header.stamp) for t in message.transforms}) == 1
        named |= {(t.header.frame_id, t.child_frame_id) for t in message.transforms}
    frames = {name for pair in named for name in pair}
    assert frames <= links, f'frames not in the URDF: {sorted(frames - links)}'
    assert {c for _, c in plant.frames.moving} <= {c for _, c in named}
    assert found[msgs.TOPIC_ENVIRONMENT], f'no {msgs.TOPIC_ENVIRONMENT}'
    if plant.description.has_ft_sensor:
        assert sorted({_ns(m.header.stamp) for m in arrows if _ns(m.header.stamp) <= last}) \
            == sorted(set(ticks))
        assert {m.header.frame_id for m in arrows} == {plant.description.ft_frame} <= links
    else:
        assert not arrows
    return found
