"""The one QoS profile every topic of the package uses, and its rosbag2 YAML form."""
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: Reliable, keep-last, volatile: what `ros2 topic echo` and rosbag2 match by default. Deep
#: enough that a burst of lockstep commands (a replay at full speed) is not overwritten.
QUEUE_DEPTH = 1000


def topic_qos(depth: int = QUEUE_DEPTH) -> QoSProfile:
    """QoS for state, command and event topics."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE,
                      liveliness=LivelinessPolicy.AUTOMATIC)


def clock_qos() -> QoSProfile:
    """QoS for /clock (rclpy's time source subscribes with depth 1, reliable... or best effort)."""
    return topic_qos(depth=1)


# rmw's "infinite" duration, as rosbag2 writes it in offered_qos_profiles.
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def offered_qos_yaml(profile: QoSProfile) -> str:
    """`offered_qos_profiles` channel metadata in Jazzy's YAML form (all nine keys)."""

    def duration(value) -> dict:
        ns = value.nanoseconds
        return _INFINITE if ns == 0 else {'sec': ns // 10**9, 'nsec': ns % 10**9}

    def name(policy) -> str:
        return policy.name.lower()

    lines = [f'- history: {name(profile.history)}', f'  depth: {profile.depth}',
             f'  reliability: {name(profile.reliability)}',
             f'  durability: {name(profile.durability)}']
    for key, value in (('deadline', profile.deadline), ('lifespan', profile.lifespan)):
        d = duration(value)
        lines += [f'  {key}:', f"    sec: {d['sec']}", f"    nsec: {d['nsec']}"]
    lines.append(f'  liveliness: {name(profile.liveliness)}')
    d = duration(profile.liveliness_lease_duration)
    lines += ['  liveliness_lease_duration:', f"    sec: {d['sec']}", f"    nsec: {d['nsec']}"]
    lines.append('  avoid_ros_namespace_conventions: '
                 + ('true' if profile.avoid_ros_namespace_conventions else 'false'))
    return '\n'.join(lines)
