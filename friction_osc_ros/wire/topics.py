"""The plant's topics in one table: name, type, QoS, unit, recorded or not, when published.

sim_node creates its publishers and subscriptions from it, the recorder and the in-process
scenario log declare their channels from it, the Foxglove bridge serves it, `load_log` finds
the roles it reads by it, and the docs' interface table is generated from it. Names are relative
(namespaces and remapping work) except the graph-wide `/clock` and `/diagnostics`; a log of a
plant in the root namespace holds them as '/' + name.
"""
from dataclasses import dataclass
import enum
from typing import Optional


class Direction(enum.StrEnum):
    """Whether the plant publishes a topic or subscribes to it."""

    OUT = 'out'
    IN = 'in'


class When(enum.StrEnum):
    """When a topic exists (is created, recorded and served)."""

    ALWAYS = 'always'
    LOCKSTEP = 'lockstep'  # time_mode lockstep (the plant's /clock)
    ACTUATOR = 'actuator'  # with realism or a scenario (the actuator model's command and force)
    BRISTLES = 'bristles'  # with a law that has bristles (LuGre)
    REFERENCE = 'reference'  # a scenario with a reference
    REALTIME = 'realtime'  # time_mode realtime (the loop has deadlines)
    ANSWERED = 'answered'  # a scenario with realtime controller timing (answers are not awaited)


@dataclass(frozen=True)
class Topic:
    """One row of the table."""

    name: str
    type: str
    direction: Direction
    unit: str
    published: str
    when: When = When.ALWAYS
    qos: str = 'state'  # 'state' (reliable, keep last 1000) or 'clock' (depth 1)
    recorded: bool = True
    #: Only a node has it (its health): not part of a run's log written in-process.
    node_only: bool = False

    def resolved(self, namespace: str = '/') -> str:
        """The absolute name in `namespace`."""
        if self.name.startswith('/'):
            return self.name
        if self.name.startswith('~/'):  # private: under the node's name
            return namespace.rstrip('/') + '/friction_oscillator/' + self.name[2:]
        return namespace.rstrip('/') + '/' + self.name


JOINT_STATES = Topic(
    'joint_states', 'sensor_msgs/msg/JointState', Direction.OUT,
    'position m, velocity m/s, effort (friction) N',
    'every step: what the sensors measure (the exact state without realism); none for a '
    'dropped sample')
GROUND_TRUTH = Topic(
    'ground_truth/joint_states', 'sensor_msgs/msg/JointState', Direction.OUT,
    'position m, velocity m/s, effort (friction) N', 'every step: the exact state')
FRICTION = Topic('friction', 'geometry_msgs/msg/WrenchStamped', Direction.OUT, 'force.x N',
                 'every step: the friction force on the mass')
STICK = Topic('stick', 'std_msgs/msg/Bool', Direction.OUT, '',
              'every step: true while the mass sticks to the belt')
EVENTS = Topic('events', 'sensor_msgs/msg/JointState', Direction.OUT,
               'position m, velocity m/s, effort N',
               "at each transition: name ['stick'] or ['slip'], stamped at its time")
ACTUATOR_COMMAND = Topic(
    'actuator/command', 'geometry_msgs/msg/WrenchStamped', Direction.OUT, 'force.x N',
    'every step: the force command in effect', when=When.ACTUATOR)
ACTUATOR_FORCE = Topic(
    'actuator/force', 'geometry_msgs/msg/WrenchStamped', Direction.OUT, 'force.x N',
    'every step: the force the actuator model applies', when=When.ACTUATOR)
REFERENCE = Topic(
    'reference', 'sensor_msgs/msg/JointState', Direction.OUT, 'position m, velocity m/s',
    "every step, before the state: the scenario's reference (name [joint_name]; NaN where "
    'the scenario gives none)', when=When.REFERENCE)
BELT_SPEED = Topic('base_velocity/state', 'geometry_msgs/msg/TwistStamped', Direction.OUT,
                   'twist.linear.x m/s',
                   'every step, before the state and with its stamp: the belt speed v0 in '
                   'effect (the one owner: the base_velocity topic and parameter command it)')
BRISTLE_DEFLECTION = Topic('bristle_deflection', 'std_msgs/msg/Float64', Direction.OUT, 'm',
                           'every step: the mean bristle deflection z', when=When.BRISTLES)
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', Direction.OUT, 's',
              'every step: simulated time', when=When.LOCKSTEP, qos='clock')
TIMING = Topic('~/timing', 'std_msgs/msg/Float64', Direction.OUT, 's',
               'every realtime step: how late it started against its deadline',
               when=When.REALTIME, node_only=True)
ANSWER_AGE = Topic('~/answer_age', 'std_msgs/msg/Float64', Direction.OUT, 's',
                   'every step of a realtime scenario: the age of the command in effect (inf '
                   'before the first answer)', when=When.ANSWERED, node_only=True)
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', Direction.OUT, '',
                    'about 1 Hz: loop health and cycle analytics', node_only=True)
BASE_VELOCITY = Topic('base_velocity', 'std_msgs/msg/Float64', Direction.IN, 'm/s',
                      'the belt speed v0 from now on (within max_base_velocity)')
FORCE_COMMAND = Topic('force_command', 'std_msgs/msg/Float64', Direction.IN, 'N',
                      'the force on the mass (within max_force; 0 after command_timeout)')
JOINT_COMMANDS = Topic('joint_commands', 'sensor_msgs/msg/JointState', Direction.IN,
                       'effort N',
                       "one effort per joint, in the order of `name` (ros2_control's topic "
                       'hardware interface): the effort of joint_name is the force command')

#: Every topic, in the order the node creates them (publications, then subscriptions).
TOPICS: tuple[Topic, ...] = (REFERENCE, JOINT_STATES, GROUND_TRUTH, FRICTION, STICK, EVENTS,
                             BELT_SPEED,
                             ACTUATOR_COMMAND, ACTUATOR_FORCE, BRISTLE_DEFLECTION, CLOCK,
                             TIMING, ANSWER_AGE, DIAGNOSTICS, BASE_VELOCITY, FORCE_COMMAND,
                             JOINT_COMMANDS)
COMMANDS = tuple(t for t in TOPICS if t.direction is Direction.IN)


def active(*, lockstep: bool, actuator: bool, bristles: bool, reference: bool = False,
           node: bool = True, timed: Optional[bool] = None,
           answered: bool = False) -> tuple[Topic, ...]:
    """The topics a plant with these features has (`node`: False for an in-process log).

    `timed`: its steps keep wall-clock deadlines (default: not lockstep; a scenario with
    realtime controller timing is both, and `answered`: its answers are timed too).
    """
    present = {When.ALWAYS: True, When.LOCKSTEP: lockstep, When.ACTUATOR: actuator,
               When.BRISTLES: bristles, When.REFERENCE: reference,
               When.REALTIME: not lockstep if timed is None else timed,
               When.ANSWERED: answered}
    return tuple(t for t in TOPICS if present[t.when] and (node or not t.node_only))


def role(topic: str) -> Optional[Topic]:
    """The row of a recorded topic name (any namespace), or None.

    '/ns/ground_truth/joint_states' is GROUND_TRUTH, '/ns/joint_states' is JOINT_STATES.
    """
    name = topic.rstrip('/')
    best = None
    for row in TOPICS:
        bare = row.name.lstrip('/~')
        if name == row.name or name.endswith('/' + bare) or name == bare:
            if best is None or len(row.name) > len(best.name):
                best = row
    return best
