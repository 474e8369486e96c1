"""Plant and replay in the Foxglove app without a ROS install: a Foxglove WebSocket server.

Every topic a node publishes is a channel with `cdr` messages and `ros2msg` schemas (the app
decodes them as ROS 2 messages). For sim_node also: its parameters can be read and set (through
the node, so with the same validation as a ROS parameter set: a refused value comes back
unchanged, with the reason as a status message); ~/reset, ~/pause and ~/step are services;
clients may publish on `base_velocity` and `force_command` (cdr or json `{"data": value}`); the
plant's time is broadcast. For replay_node: playback control (play, pause, speed, seek). Uses
foxglove-sdk, an optional dependency (`pip install foxglove-sdk`).
"""
import json
import os
import re
import select
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Optional, Protocol

from rclpy.parameter import Parameter as RosParameter
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64

from ..wire import cdr
from . import msgdefs

#: Shortest interval between two time broadcasts [s] (the app needs no more than its frame rate).
TIME_PERIOD = 0.02


def _import_sdk() -> Any:
    try:
        import foxglove
        import foxglove.websocket  # noqa: F401 (the server half)
    except ImportError:
        raise RuntimeError('`foxglove_port` needs the foxglove-sdk package, which is not '
                           'installed: pip install foxglove-sdk') from None
    return foxglove


def _service_text(type_name: str) -> tuple[str, str]:
    """The request and response definitions of an installed `pkg/srv/Type` (ros2msg text)."""
    package, _, name = type_name.split('/')
    from ament_index_python.packages import get_package_share_directory
    path = os.path.join(get_package_share_directory(package), 'srv', f'{name}.srv')
    with open(path, encoding='utf-8') as f:
        parts = _SEPARATOR.split(f.read(), maxsplit=1)  # a line of ---, the first may be it
    request, response = (parts + [''])[:2]
    return _definition(request), _definition(response)


#: The line between a .srv's request and response.
_SEPARATOR = re.compile(r'^---[ \t]*$', re.MULTILINE)


def _definition(text: str) -> str:
    """A ros2msg definition as the app parses it ('' for an empty request, as Trigger's)."""
    text = text.strip()
    return text + '\n' if text else ''


class Playback(Protocol):
    """What a replaying node offers the app's playback controls."""

    def playback_control(self, command: str, speed: float, seek_ns: Optional[int]
                         ) -> tuple[str, int, float, bool]:
        """Apply 'play' or 'pause', the speed and a seek; (status, time, speed, did_seek)."""


#: How long the relay may take to listen [s].
RELAY_START = 20.0


def _start_relay(address: str, port: int, upstream: int) -> tuple[subprocess.Popen, int]:
    """The relay process listening on (address, port) for either name, and its port."""
    try:
        import websockets  # noqa: F401 (the relay's)
    except ImportError:
        raise RuntimeError('`foxglove_port` needs the websockets package, which is not '
                           "installed (pip install 'friction_osc_ros[foxglove]')") from None
    relay = subprocess.Popen(
        [sys.executable, '-m', 'friction_osc_ros.ros.foxglove_names', address, str(port),
         str(upstream), str(os.getpid())], stdout=subprocess.PIPE, stdin=subprocess.DEVNULL,
        text=True)
    assert relay.stdout is not None
    ready, _, _ = select.select([relay.stdout], [], [], RELAY_START)
    line = relay.stdout.readline().strip() if ready else ''
    if not line.isdigit():
        relay.kill()
        relay.wait()
        raise RuntimeError(f'{address}:{port}: ' + (line.removeprefix('error: ') if line else
                           f'the Foxglove relay did not listen within {RELAY_START:g} s'))
    relay.stdout.close()
    return relay, int(line)


class FoxgloveBridge:
    """A Foxglove WebSocket server in front of a node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose parameters are served.
    address, port : str, int
        Where to listen (port 0: any free port, see `port`).
    topics : list of (str, str)
        Resolved topic name and message type (``pkg/msg/Type``) of every topic to serve.
    services : dict
        Resolved service name -> (service class, handler(request, response) -> response).
    inputs : dict
        Resolved topic name -> callback taking a std_msgs/Float64 (what clients may publish).
    parameters : bool
        Serve the node's parameters (get and set).
    playback : Playback, optional
        Playback controls over `time_range` (ns), for a replay.
    time_range : (int, int), optional
        First and last log time of the replayed data [ns].
    """

    def __init__(self, node: Any, address: str, port: int, topics: list[tuple[str, str]],
                 services: Optional[dict[str, tuple[Any, Callable[[Any, Any], Any]]]] = None,
                 inputs: Optional[dict[str, Callable[[Float64], None]]] = None,
                 parameters: bool = True, playback: Optional[Playback] = None,
                 time_range: Optional[tuple[int, int]] = None) -> None:
        sdk = _import_sdk()
        from foxglove import Schema
        from foxglove.websocket import Capability
        self._sdk, self._node, self._inputs = sdk, node, inputs or {}
        self._playback = playback
        self._context = sdk.Context()
        self._channels = {
            topic: sdk.Channel(topic, message_encoding='cdr', context=self._context,
                               schema=Schema(name=type_name, encoding='ros2msg',
                                             data=msgdefs.message_definition(type_name).encode()))
            for topic, type_name in topics}
        self._client_channels: dict[tuple[int, int], tuple[str, str]] = {}
        self._lock = threading.Lock()
        self._next_time = 0.0
        capabilities = [Capability.Time]
        if self._inputs:
            capabilities.append(Capability.ClientPublish)
        if parameters:
            capabilities.append(Capability.Parameters)
        if services:
            capabilities.append(Capability.Services)
        self.server = sdk.start_server(  # on loopback: clients reach it through the relay
            name=node.get_fully_qualified_name(), host='127.0.0.1', port=0,
            capabilities=capabilities, server_listener=self,
            supported_encodings=['cdr', 'json'],
            services=[self._service(name, cls, handler)
                      for name, (cls, handler) in (services or {}).items()],
            playback_time_range=time_range if playback is not None else None,
            context=self._context)
        try:
            self._relay, self._port = _start_relay(address, port, int(self.server.port))
        except RuntimeError:
            self.server.stop()
            raise

    @property
    def port(self) -> int:
        """The port clients connect to (either name of the protocol: `foxglove_names`)."""
        return self._port

    def _service(self, name: str, cls: Any, handler: Callable[[Any, Any], Any]) -> Any:
        from foxglove import MessageSchema, Schema, Service, ServiceSchema
        type_name = msgdefs.type_name_of(cls)
        request_text, response_text = _service_text(type_name)

        def schema(part: str, text: str) -> Any:
            return MessageSchema(encoding='cdr', schema=Schema(
                name=f'{type_name}_{part}', encoding='ros2msg', data=text.encode()))

        def call(request: Any) -> bytes:
            decoded = (deserialize_message(request.payload, cls.Request) if request.payload
                       else cls.Request())
            return serialize_message(handler(decoded, cls.Response()))

        return Service(name, schema=ServiceSchema(type_name, request=schema(
            'Request', request_text), response=schema('Response', response_text)), handler=call)

    # ------------------------------------------------------------------ plant -> clients
    def log(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Send the CDR bytes of one message on `topic` to the subscribed clients."""
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(data, log_time=stamp_ns)

    def time(self, stamp_ns: int) -> None:
        """The plant's time, at most every TIME_PERIOD of wall time."""
        now = time.monotonic()
        if now >= self._next_time:
            self._next_time = now + TIME_PERIOD
            self.server.broadcast_time(stamp_ns)

    def close(self) -> None:
        """Stop the relay and the server."""
        self._relay.terminate()
        try:
            self._relay.wait(2.0)
        except subprocess.TimeoutExpired:
            self._relay.kill()
            self._relay.wait()
        self.server.stop()

    # ------------------------------------------------------------------ clients -> plant
    # The SDK calls every method of its ServerListener protocol; those not needed do nothing.
    def on_subscribe(self, client: Any, channel: Any) -> None:  # noqa: D102
        return None

    def on_unsubscribe(self, client: Any, channel: Any) -> None:  # noqa: D102
        return None

    def on_parameters_subscribe(self, param_names: list[str]) -> None:  # noqa: D102
        return None

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:  # noqa: D102
        return None

    def on_connection_graph_subscribe(self) -> None:  # noqa: D102
        return None

    def on_connection_graph_unsubscribe(self) -> None:  # noqa: D102
        return None

    def on_playback_control_request(self, request: Any) -> Any:  # noqa: D102
        if self._playback is None:
            return None
        from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus
        command = 'play' if request.playback_command == PlaybackCommand.Play else 'pause'
        status, now, speed, did_seek = self._playback.playback_control(
            command, request.playback_speed, request.seek_time)
        return PlaybackState(status=getattr(PlaybackStatus, status), current_time=now,
                             playback_speed=speed, did_seek=did_seek,
                             request_id=request.request_id)

    def playback_state(self, status: str, now: int, speed: float) -> None:
        """Tell the clients the playback state changed by itself (e.g. 'Ended')."""
        from foxglove.websocket import PlaybackState, PlaybackStatus
        self.server.broadcast_playback_state(PlaybackState(
            status=getattr(PlaybackStatus, status), current_time=now, playback_speed=speed,
            did_seek=False, request_id=None))

    def on_client_advertise(self, client: Any, channel: Any) -> None:  # noqa: D102
        topic = self._resolve(channel.topic)
        if topic not in self._inputs:
            self._status(f'{channel.topic}: clients may publish only on '
                         f'{", ".join(sorted(self._inputs))}', 'Warning')
            return
        with self._lock:
            self._client_channels[(client.id, channel.id)] = (topic, channel.encoding)

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:  # noqa: D102
        with self._lock:
            self._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client: Any, client_channel_id: int,  # noqa: D102
                        data: bytes) -> None:
        with self._lock:
            found = self._client_channels.get((client.id, client_channel_id))
        if found is None:
            return
        topic, encoding = found
        try:
            if encoding == 'json':
                value = float(json.loads(data)['data'])
            else:
                decoded = cdr.float64_value(bytes(data))
                if decoded is None:
                    raise cdr.CdrError(f'{len(data)} bytes of no plain CDR Float64')
                value = decoded
        except Exception as error:  # untrusted bytes: json ValueError, KeyError, CdrError
            self._status(f'{topic}: not a std_msgs/Float64 in {encoding} '
                         f'({str(error).splitlines()[0]})', 'Warning')
            return
        self._inputs[topic](Float64(data=value))

    def on_get_parameters(self, client: Any, param_names: list[str],  # noqa: D102
                          request_id: Any = None) -> list[Any]:
        return self._values(param_names)

    def on_set_parameters(self, client: Any, parameters: list[Any],  # noqa: D102
                          request_id: Any = None) -> list[Any]:
        names = []
        for parameter in parameters:
            names.append(parameter.name)
            reason = self._set(parameter.name, parameter.get_value())
            if reason:
                self._status(f'parameter {parameter.name} not set: {reason}', 'Error')
        values = self._values(names)
        self.server.publish_parameter_values(values)
        return values

    def _set(self, name: str, value: Any) -> str:
        """Set one node parameter as a ROS client would; the refusal's reason, or ''."""
        node = self._node
        if not node.has_parameter(name):
            return 'no such parameter'
        current = node.get_parameter(name).value
        if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)  # JSON has one number type
        try:
            result = node.set_parameters([RosParameter(name, value=value)])[0]
        except Exception as error:  # rclpy's type and read-only refusals are exceptions
            return str(error)
        return '' if result.successful else result.reason

    def _values(self, names: list[str]) -> list[Any]:
        from foxglove import Parameter
        node = self._node
        wanted = names or sorted(node._parameters)
        return [Parameter(name, value=node.get_parameter(name).value)
                for name in wanted if node.has_parameter(name)]

    def _resolve(self, topic: str) -> str:
        try:
            return self._node.resolve_topic_name(topic)
        except Exception:
            return topic

    def _status(self, message: str, level: str) -> None:
        self.server.publish_status(message, getattr(self._sdk.websocket.StatusLevel, level))
