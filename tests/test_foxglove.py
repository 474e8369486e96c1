"""sim_node's Foxglove WebSocket server, spoken to by an independent client (`websockets`).

The client implements the Foxglove WebSocket protocol itself (JSON control messages, binary
message data and service calls, little endian): advertise, subscribe, decode a JointState with
rclpy, get and set parameters (a bad value refused with its reason), call ~/reset, publish a
command and see the state change.
"""
import asyncio
import json
import os
import socket
import struct
import subprocess
import sys
import time
from typing import Optional

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

websockets = pytest.importorskip('websockets', reason='the websockets test client is needed')
pytest.importorskip('foxglove', reason='foxglove-sdk (the optional Foxglove server) is needed')

from conftest import REPO  # noqa: E402

pytestmark = pytest.mark.ros

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """The protocol's client side, written from its specification."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.services: dict[str, dict] = {}
        self.statuses: list[dict] = []
        self.parameters: list[dict] = []
        self.messages: dict[int, list[tuple[int, bytes]]] = {}
        self.responses: dict[int, bytes] = {}
        self.server_info: dict = {}
        self.times: list[int] = []

    async def pump(self, until, timeout: float = 15.0) -> bool:
        deadline = time.monotonic() + timeout
        while not until():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            try:
                raw = await asyncio.wait_for(self.ws.recv(), remaining)
            except asyncio.TimeoutError:
                return until()
            self._take(raw)
        return True

    def _take(self, raw) -> None:
        if isinstance(raw, bytes):
            op = raw[0]
            if op == 0x01:  # message data: subscription id, log time, payload
                sub, log_time = struct.unpack_from('<IQ', raw, 1)
                self.messages.setdefault(sub, []).append((log_time, raw[13:]))
            elif op == 0x02:  # time
                self.times.append(struct.unpack_from('<Q', raw, 1)[0])
            elif op == 0x03:  # service call response
                _, call, n = struct.unpack_from('<III', raw, 1)
                self.responses[call] = raw[13 + n:]
            return
        msg = json.loads(raw)
        op = msg['op']
        if op == 'serverInfo':
            self.server_info = msg
        elif op == 'advertise':
            for channel in msg['channels']:
                self.channels[channel['topic']] = channel
        elif op == 'advertiseServices':
            for service in msg['services']:
                self.services[service['name']] = service
        elif op == 'status':
            self.statuses.append(msg)
        elif op == 'parameterValues':
            self.parameters.append(msg)

    async def send(self, **msg) -> None:
        await self.ws.send(json.dumps(msg))


async def _session(port: int, probe) -> None:
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS,
                                  max_size=None) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        c = FoxgloveClient(ws)
        topics = {'/joint_states', '/friction', '/stick', '/diagnostics',
                  '/ground_truth/joint_states'}
        assert await c.pump(lambda: topics <= set(c.channels) and len(c.services) == 3)
        assert {'clientPublish', 'parameters', 'services', 'time'} <= set(
            c.server_info['capabilities'])
        channel = c.channels['/joint_states']
        assert channel['encoding'] == 'cdr' and channel['schemaName'] == \
            'sensor_msgs/msg/JointState' and channel['schemaEncoding'] == 'ros2msg'
        assert 'float64[] position' in channel['schema']
        # The shipped layout reads only topics served here, and fields their schemas have.
        with open(os.path.join(REPO, 'config', 'foxglove', 'friction_oscillator.json')) as f:
            layout = json.load(f)
        paths = [p['value'] for panel in layout['configById'].values()
                 for p in panel.get('paths', []) + [panel.get('xAxisPath') or {'value': ''}]
                 if p['value']]
        paths += [panel['topicToRender'] for panel in layout['configById'].values()
                  if 'topicToRender' in panel]
        assert len(paths) >= 6
        for key, panel in layout['configById'].items():  # Foxglove's key and Lichtblick's
            assert panel['foxglovePanelTitle'] == panel['lichtblickPanelTitle'], key
            assert 'title' not in panel, key
        assert layout['configById']['Plot!phase']['isSynced'] is False  # its own x axis
        # a synced stick panel spans the whole run and drags the time plot's 20 s window with it
        assert layout['configById']['StateTransitions!stick']['isSynced'] is False
        assert layout['configById']['Plot!history']['followingViewWidth'] == 20
        for path in paths:
            topic, _, field = path.partition('.')
            assert topic in c.channels, path
            if field:
                assert f' {field.split(".")[0].split("[")[0]}' in c.channels[topic]['schema']

        # Subscribe and decode JointStates with rclpy.
        await c.send(op='subscribe', subscriptions=[{'id': 7, 'channelId': channel['id']}])
        assert await c.pump(lambda: len(c.messages.get(7, [])) >= 20)
        states = [deserialize_message(data, JointState) for _, data in c.messages[7]]
        assert states[0].name == ['mass'] and len(states[0].position) == 1
        assert await c.pump(lambda: len(c.times) > 0)

        # Parameters: read; a bad value is refused with its reason; a good one is set.
        await c.send(op='getParameters', parameterNames=['mass', 'mu_kinetic'], id='get')
        assert await c.pump(lambda: any(p.get('id') == 'get' for p in c.parameters))
        got = {p['name']: p['value'] for p in c.parameters[-1]['parameters']}
        assert got == {'mass': 1.0, 'mu_kinetic': 0.8}
        await c.send(op='setParameters', parameters=[{'name': 'mu_kinetic', 'value': 5.0}],
                     id='bad')
        assert await c.pump(lambda: any('mu_kinetic' in s['message'] for s in c.statuses))
        refusal = next(s for s in c.statuses if 'mu_kinetic' in s['message'])
        assert 'mu_static' in refusal['message'] and refusal['level'] == 2  # the reason
        await c.send(op='getParameters', parameterNames=['mu_kinetic'], id='after-bad')
        assert await c.pump(lambda: any(p.get('id') == 'after-bad' for p in c.parameters))
        assert c.parameters[-1]['parameters'][0]['value'] == 0.8  # unchanged
        await c.send(op='setParameters', parameters=[{'name': 'mu_kinetic', 'value': 0.7}],
                     id='good')
        await c.send(op='getParameters', parameterNames=['mu_kinetic'], id='after-good')
        assert await c.pump(lambda: any(p.get('id') == 'after-good' for p in c.parameters))
        assert c.parameters[-1]['parameters'][0]['value'] == 0.7

        # Call ~/reset (a std_srvs/Trigger in CDR).
        service = c.services['/friction_oscillator/reset']
        assert service['type'] == 'std_srvs/srv/Trigger'
        # Every advertised schema parses as ros2msg (an empty request is an empty message,
        # not a '---' the app fails to parse), Trigger's response has its two fields.
        for advertised in c.services.values():
            for part in ('request', 'response'):
                text = (advertised.get(part) or {}).get('schema',
                                                        advertised.get(f'{part}Schema', ''))
                assert _ros2msg_fields(text) is not None, (advertised['name'], part, text)
        response = service.get('response') or {}
        assert _ros2msg_fields(response.get('schema', service.get('responseSchema', ''))) == [
            ('bool', 'success'), ('string', 'message')]
        encoding = b'cdr'
        request = serialize_message(Trigger.Request())
        await ws.send(struct.pack('<BIII', 0x02, service['id'], 42, len(encoding)) + encoding
                      + request)
        assert await c.pump(lambda: 42 in c.responses)
        assert deserialize_message(c.responses[42], Trigger.Response).success

        # Publish a force command (cdr) and see the state move to the new equilibrium.
        await c.send(op='advertise', channels=[{'id': 3, 'topic': '/force_command',
                                                'encoding': 'cdr',
                                                'schemaName': 'std_msgs/msg/Float64'}])
        await asyncio.sleep(0.2)
        # A payload that is no Float64 is refused with a status; nothing else happens.
        await ws.send(struct.pack('<BI', 0x01, 3) + b'\x00\x01')
        assert await c.pump(lambda: any('not a std_msgs/Float64' in s['message']
                                        for s in c.statuses))
        c.messages[7].clear()
        for _ in range(5):
            await ws.send(struct.pack('<BI', 0x01, 3) + serialize_message(Float64(data=20.0)))
            await asyncio.sleep(0.05)

        checked = 0

        def moved() -> bool:  # each state decoded once (at 1 kHz a rescan falls behind)
            nonlocal checked
            fresh = c.messages.get(7, [])[checked:]
            checked += len(fresh)
            return any(deserialize_message(d, JointState).position[0] > 10.0 for _, d in fresh)
        assert await c.pump(moved, timeout=20.0)


def _wait_for_port(port: int, node) -> None:
    """Until the plant's Foxglove port accepts a connection (60 s at most)."""
    deadline = time.monotonic() + 60.0
    while True:
        try:
            socket.create_connection(('127.0.0.1', port), timeout=0.5).close()
            return
        except OSError:
            assert node.proc.poll() is None, 'sim_node exited'
            assert time.monotonic() < deadline, 'the Foxglove server did not come up'
            time.sleep(0.2)


def test_the_plant_speaks_the_foxglove_websocket_protocol(launch, probe):
    port = _free_port()
    node = launch(foxglove_port=port, command_timeout=0.0)
    _wait_for_port(port, node)
    asyncio.run(_session(port, probe))
    assert node.proc.poll() is None
    assert 'Callback failed' not in node.log_path.read_text()  # every listener call handled

    async def old_client() -> Optional[str]:
        """A client that offers only the old name (Foxglove Studio <= 1.87, older Lichtblick)."""
        async with websockets.connect(f'ws://127.0.0.1:{port}',
                                      subprotocols=['foxglove.websocket.v1']) as ws:
            hello = json.loads(await ws.recv())  # the server's first frame, relayed as it is
            return f'{ws.subprotocol} {hello["op"]}'

    # foxglove-sdk serves foxglove.sdk.v1 only; the relay serves both names
    assert asyncio.run(old_client()) == 'foxglove.websocket.v1 serverInfo'


def test_a_missing_sdk_is_one_line(launch, tmp_path):
    # Hide foxglove-sdk from the node: a clear one-line start-up error, exit 1.
    shadow = tmp_path / 'shadow'
    shadow.mkdir()
    (shadow / 'foxglove.py').write_text('raise ImportError("hidden for the test")\n')
    env = dict(os.environ, PYTHONPATH=f'{shadow}{os.pathsep}' + os.environ.get('PYTHONPATH', ''))
    proc = subprocess.run([sys.executable, '-m', 'friction_osc_ros.ros.sim_node', '--ros-args',
                           '-p', 'foxglove_port:=8765'], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 1
    lines = [line for line in proc.stdout.splitlines() if 'foxglove' in line]
    assert len(lines) == 1 and 'pip install foxglove-sdk' in lines[0], proc.stdout + proc.stderr


def _wait_for_server(node, port: int) -> None:
    deadline = time.monotonic() + 30.0
    while True:
        try:
            socket.create_connection(('127.0.0.1', port), timeout=0.5).close()
            return
        except OSError:
            assert node.proc.poll() is None, node.log_path.read_text()
            assert time.monotonic() < deadline, 'the Foxglove server did not come up'
            time.sleep(0.2)


async def _replay_session(port: int) -> list[tuple[int, bytes]]:
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS,
                                  max_size=None) as ws:
        c = FoxgloveClient(ws)
        assert await c.pump(lambda: '/joint_states' in c.channels)
        capabilities = {name.lower() for name in c.server_info['capabilities']}
        assert 'playbackcontrol' in capabilities and 'parameters' not in capabilities
        channel = c.channels['/joint_states']
        assert channel['schemaName'] == 'sensor_msgs/msg/JointState'
        await c.send(op='subscribe', subscriptions=[{'id': 1, 'channelId': channel['id']}])
        assert await c.pump(lambda: len(c.messages.get(1, [])) >= 200, timeout=30.0)
        return c.messages[1]


def test_replay_serves_the_bag_and_stays_up_at_its_end(launch, tmp_path):
    from mcapfixtures import state_log
    path = tmp_path / 'bag.mcap'
    path.write_bytes(state_log(2000))
    port = _free_port()
    node = launch('friction_osc_ros.ros.replay_node', bag=str(path), foxglove_port=port,
                  wait_for_subscribers=0.0)
    _wait_for_server(node, port)
    received = asyncio.run(_replay_session(port))
    states = [deserialize_message(data, JointState) for _, data in received]
    log_times = [t for t, _ in received]
    assert log_times == sorted(log_times)
    for (log_time, _), state in zip(received, states, strict=True):
        k = log_time // 1_000_000  # the fixture's state k: x = k, v = 2k at k ms
        assert state.position[0] == k and state.velocity[0] == 2 * k
    time.sleep(3.0)  # 2 s of bag: it has ended
    assert node.proc.poll() is None  # with Foxglove the replay stays up for seeks
    assert 'Callback failed' not in node.log_path.read_text()


def test_replay_playback_controls(rclpy_context, tmp_path):
    from types import SimpleNamespace

    from foxglove.websocket import PlaybackCommand, PlaybackStatus
    from mcapfixtures import state_log
    from rclpy.parameter import Parameter

    from friction_osc_ros.ros.replay_node import ReplayNode
    path = tmp_path / 'bag.mcap'
    path.write_bytes(state_log(5000))
    node = ReplayNode(parameter_overrides=[
        Parameter('bag', value=str(path)), Parameter('foxglove_port', value=_free_port()),
        Parameter('wait_for_subscribers', value=0.0)])
    try:
        deadline = time.monotonic() + 10.0
        while node._start_wall is None:  # past the discovery settle: playing
            node._tick()
            assert time.monotonic() < deadline
        time.sleep(0.1)
        status, paused_at, speed, seeked = node.playback_control('pause', 1.0, None)
        assert status == 'Paused' and not seeked and paused_at > 1_000_000
        time.sleep(0.2)
        for _ in range(20):
            node._tick()
        assert node._playback_ns(node.get_clock().now().nanoseconds) == paused_at  # frozen
        status, at, speed, seeked = node.playback_control('play', 2.0, 3_000_000_000)
        assert (status, at, speed, seeked) == ('Playing', 3_000_000_000, 2.0, True)
        node._tick()  # reopens the stream at the seek
        assert node._next is not None and node._next[2] >= 3_000_000_000
        time.sleep(0.2)
        position = node._playback_ns(node.get_clock().now().nanoseconds)
        assert position >= 3_000_000_000 + 0.4e9 * 0.99  # at 2x for at least 0.2 s of wall
        # A seek past the end is clamped; the bridge turns the app's request into these calls.
        request = SimpleNamespace(playback_command=PlaybackCommand.Pause, playback_speed=1.0,
                                  seek_time=10**15, request_id='r1')
        state = node._foxglove.on_playback_control_request(request)
        assert state.status == PlaybackStatus.Paused and state.request_id == 'r1'
        assert state.current_time == 5_000_000_000 and state.did_seek
    finally:
        node.shutdown()
        node.destroy_node()


def _ros2msg_fields(text: str):
    """(type, name) of each field of a ros2msg definition; None if a line is no field."""
    import re
    fields = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r'([A-Za-z][\w/]*(?:\[[^\]]*\])?(?:<=\d+)?)\s+([a-z][\w]*)'
                             r'(\s*=?\s*.*)?', line)
        if match is None:
            return None
        fields.append((match.group(1), match.group(2)))
    return fields


NPM_PACKAGES = ('@foxglove/ws-protocol@0.8.0', '@foxglove/rosmsg2-serialization@3.1.0',
                '@foxglove/rosmsg@5.0.5', 'ws@8.23.4')


@pytest.fixture(scope='session')
def ws_protocol_client(tmp_path_factory):
    """The npm client, installed once a session (skipped where node or npm is missing)."""
    import shutil
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('node and npm are needed for the @foxglove/ws-protocol client')
    folder = tmp_path_factory.mktemp('npm')
    installed = subprocess.run([npm, 'install', '--no-audit', '--no-fund', '--silent',
                                *NPM_PACKAGES], cwd=folder, capture_output=True, text=True,
                               timeout=600)
    assert installed.returncode == 0, installed.stderr
    script = folder / 'client.js'
    shutil.copy(os.path.join(REPO, 'tests', 'js', 'ws_protocol_client.js'), script)
    return node, script


def test_the_ws_protocol_client_with_its_defaults_decodes_every_channel(launch, probe,
                                                                         ws_protocol_client):
    """@foxglove/ws-protocol offers only foxglove.websocket.v1: the relay serves it."""
    node_bin, script = ws_protocol_client
    port = _free_port()
    from rosprobe import Plant
    node = launch(foxglove_port=port, rate=200.0)
    Plant(probe).wait_ready(timeout=60.0)
    _wait_for_port(port, node)
    ran = subprocess.run([node_bin, str(script), f'ws://127.0.0.1:{port}', '60'],
                         capture_output=True, text=True, timeout=120)
    report = json.loads(ran.stdout.strip().splitlines()[-1])
    assert ran.returncode == 0, report
    assert report['subprotocol'] == 'foxglove.websocket.v1'
    assert set(report['decoded']) == set(report['advertised']) and not report['failed']
    assert '/joint_states' in report['decoded'] and 'position' in report['decoded'][
        '/joint_states']
    assert node.proc.poll() is None
