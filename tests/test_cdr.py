"""The hand-written CDR encoders write rclpy's bytes (padding aside) and decode to the message."""
import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from friction_osc_ros.ros import messages
from friction_osc_ros.wire import cdr


def _joint_state(ns, name, x, v, effort, frame_id):
    msg = messages.JointState(name=[name], position=[x], velocity=[v], effort=[effort])
    msg.header.stamp, msg.header.frame_id = messages.time_of(ns), frame_id
    return msg


def _wrench(ns, frame_id, force_x):
    msg = messages.WrenchStamped()
    msg.header.stamp, msg.header.frame_id = messages.time_of(ns), frame_id
    msg.wrench.force.x = force_x
    return msg

NAMES = [('mass', ''), ('a', 'b'), ('', ''), ('joint_1234', 'frame_xyz'), ('slip', 'mass'),
         ('ü', 'é'), ('abc', 'abcd'), ('abcdefg', 'a' * 17)]
STAMPS = [0, 1, 999_999_999, 10**9 + 7, (2**31 - 1) * 10**9 + 999_999_999]
VALUES = [(0.1, -0.2, 0.3), (math.inf, -math.inf, -0.0), (1e308, 5e-324, -1e-300)]


def _same(ours: bytes, theirs: bytes, template: cdr.Template) -> None:
    """Equal at every byte but the alignment padding (CDR leaves its content unspecified)."""
    assert len(ours) == len(theirs)
    masked = bytearray(theirs)
    for offset, length in template.padding:
        assert ours[offset:offset + length] == bytes(length)
        masked[offset:offset + length] = bytes(length)
    assert ours == bytes(masked)


@pytest.mark.parametrize(('name', 'frame_id'), NAMES)
def test_joint_state_and_wrench_bytes(name, frame_id):
    for ns in STAMPS:
        for x, v, effort in VALUES:
            ours = cdr.joint_state(ns, name, x, v, effort, frame_id=frame_id)
            reference = _joint_state(ns, name, x, v, effort, frame_id)
            _same(ours, serialize_message(reference), cdr.joint_state_template(name, frame_id))
            decoded = deserialize_message(ours, messages.JointState)
            assert decoded == reference
            ours = cdr.wrench_x(ns, frame_id, x)
            reference = _wrench(ns, frame_id, x)
            _same(ours, serialize_message(reference), cdr.wrench_stamped_template(frame_id))
            assert deserialize_message(ours, messages.WrenchStamped) == reference


def test_nan_is_written_as_nan():
    decoded = deserialize_message(cdr.joint_state(5, 'mass', math.nan, 0.0, 0.0),
                                  messages.JointState)
    assert math.isnan(decoded.position[0])


def test_clock_and_bool_bytes():
    for ns in STAMPS:
        _same(cdr.clock(ns), serialize_message(messages.clock(ns)), cdr.CLOCK_TEMPLATE)
    for value in (False, True):
        _same(cdr.boolean(value), serialize_message(messages.Bool(data=value)),
              cdr.BOOL_TEMPLATE)
        assert deserialize_message(cdr.boolean(value), messages.Bool).data is value
    from std_msgs.msg import Float64
    for value in (0.0, -1.5e-5, 1e300, math.inf):
        _same(cdr.float64(value), serialize_message(Float64(data=value)), cdr.FLOAT64_TEMPLATE)


def test_the_float64_decoder_reads_rclpys_bytes_and_declines_the_rest():
    import struct

    from std_msgs.msg import Float64
    for value in (0.0, -0.0, 0.25, -1.5e-5, 1e300, 5e-324, math.inf, -math.inf):
        decoded = cdr.float64_value(serialize_message(Float64(data=value)))
        assert decoded == value and math.copysign(1.0, decoded) == math.copysign(1.0, value)
    assert math.isnan(cdr.float64_value(serialize_message(Float64(data=math.nan))))
    big_endian = b'\x00\x00\x00\x00' + struct.pack('>d', -2.5)
    # the byte order comes from the encapsulation header, as rclpy reads it
    assert cdr.float64_value(big_endian) == deserialize_message(big_endian, Float64).data == -2.5
    xcdr2 = b'\x00\x07\x00\x00' + struct.pack('<d', 1.0)
    for declined in (b'', b'\x00\x01', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + bytes(7), xcdr2):
        assert cdr.float64_value(declined) is None


@pytest.mark.parametrize(('name', 'frame_id'), NAMES)
def test_the_state_decoders_read_rclpys_bytes(name, frame_id):
    for ns in STAMPS:
        for x, v, effort in VALUES:
            data = serialize_message(_joint_state(ns, name, x, v, effort, frame_id))
            assert cdr.parse_joint_state(data) == (ns, x, v, effort)
            assert cdr.parse_wrench_force_x(serialize_message(_wrench(ns, frame_id, v))) == (ns, v)
    # several joints (the first one's values), and empty sequences (NaN)
    msg = messages.JointState(name=[name, 'other', 'third'], position=[1.0, 2.0, 3.0],
                              velocity=[], effort=[-4.0, 5.0, 6.0])
    msg.header.frame_id = frame_id
    ns_, x, v, effort = cdr.parse_joint_state(serialize_message(msg))
    assert (ns_, x, effort) == (0, 1.0, -4.0) and math.isnan(v)


@pytest.mark.parametrize('little_endian', [True, False])
def test_the_decoders_take_the_byte_order_from_the_encapsulation_header(little_endian):
    """rosbags' serializer writes either byte order; the decoders read both alike."""
    import numpy as np
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=3, nanosec=5), frame_id='odd')
    state = types['sensor_msgs/msg/JointState'](
        header=header, name=['mass', 'other'], position=np.array([1.0, 2.0]),
        velocity=np.array([-0.5, 0.0]), effort=np.array([0.25, 1.0]))
    data = bytes(store.serialize_cdr(state, 'sensor_msgs/msg/JointState',
                                     little_endian=little_endian))
    assert data[1] == int(little_endian)
    assert cdr.parse_joint_state(data) == (3_000_000_005, 1.0, -0.5, 0.25)
    assert cdr.first_name(data) == 'mass'
    vector = types['geometry_msgs/msg/Vector3']
    wrench = types['geometry_msgs/msg/WrenchStamped'](
        header=header, wrench=types['geometry_msgs/msg/Wrench'](
            force=vector(x=-7.5, y=1.0, z=2.0), torque=vector(x=0.0, y=0.0, z=0.0)))
    data = bytes(store.serialize_cdr(wrench, 'geometry_msgs/msg/WrenchStamped',
                                     little_endian=little_endian))
    assert cdr.parse_wrench_force_x(data) == (3_000_000_005, -7.5)
    value = bytes(store.serialize_cdr(types['std_msgs/msg/Float64'](data=-3.25),
                                      'std_msgs/msg/Float64', little_endian=little_endian))
    assert cdr.float64_value(value) == -3.25


def test_the_decoders_refuse_other_encapsulations():
    with pytest.raises(cdr.CdrError):
        cdr.parse_joint_state(b'\x00\x07\x00\x00' + bytes(40))
    with pytest.raises(cdr.CdrError):
        cdr.byte_order(b'\x00')


def test_align_counts_from_the_end_of_the_encapsulation_header():
    assert [cdr.align(o, 8) for o in (4, 5, 12, 13)] == [4, 12, 12, 20]
    assert [cdr.align(o, 4) for o in (4, 5, 8, 9)] == [4, 8, 8, 12]
