"""Both names of the Foxglove WebSocket protocol on one port: a relay in a process of its own.

foxglove-sdk's server accepts only the subprotocol `foxglove.sdk.v1`; Foxglove Studio 1.48
(`@foxglove/studio-base`) and the `@foxglove/ws-protocol` client offer only the older name
`foxglove.websocket.v1` of the same protocol. The relay listens on the node's Foxglove port,
accepts either name, and relays every frame, as it is, to and from the SDK's server on a
loopback port. It runs as a child process (no GIL shared with the plant's loop), ends with the
node, and bounds its handshakes.

    python -m friction_osc_ros.ros.foxglove_names HOST PORT UPSTREAM_PORT PARENT_PID

prints the port it listens on, then relays until its parent is gone.
"""
import asyncio
import os
import sys
from typing import Any

#: The names a client may offer, the SDK's first.
SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
#: A handshake (the client's, or the relay's with the SDK's server) takes at most this [s].
HANDSHAKE_TIMEOUT = 10.0
#: How often the relay checks that its parent (the node) is alive [s].
PARENT_POLL = 0.5


async def _relay(source: Any, sink: Any) -> None:
    async for frame in source:
        await sink.send(frame)


async def _both_ways(client: Any, upstream: Any) -> None:
    """Relay until either side closes."""
    tasks = [asyncio.create_task(_relay(client, upstream)),
             asyncio.create_task(_relay(upstream, client))]
    done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
    for task in done:
        task.exception()  # a closed connection ends the relay; nothing to report


async def serve(host: str, port: int, upstream_port: int, parent: int) -> None:
    """Accept either name on (host, port), relay to the SDK's server; print the port."""
    import websockets
    from websockets.typing import Subprotocol

    async def handle(client: Any) -> None:
        try:
            async with websockets.connect(
                    f'ws://127.0.0.1:{upstream_port}', subprotocols=[Subprotocol(SUBPROTOCOLS[0])],
                    max_size=None, ping_interval=None,
                    open_timeout=HANDSHAKE_TIMEOUT) as upstream:
                await _both_ways(client, upstream)
        except (OSError, asyncio.TimeoutError, websockets.exceptions.WebSocketException):
            await client.close(1011, "the plant's Foxglove server did not answer")

    async with websockets.serve(handle, host, port,
                                subprotocols=[Subprotocol(name) for name in SUBPROTOCOLS],
                                max_size=None, ping_interval=None,
                                open_timeout=HANDSHAKE_TIMEOUT) as server:
        print(server.sockets[0].getsockname()[1], flush=True)
        while os.getppid() == parent:
            await asyncio.sleep(PARENT_POLL)


def main() -> None:
    """Entry point of the relay process."""
    host, port, upstream, parent = sys.argv[1:5]
    try:
        asyncio.run(serve(host, int(port), int(upstream), int(parent)))
    except OSError as error:  # the port is taken, the address is not this machine's
        print(f'error: {error.strerror or error}', flush=True)
        sys.exit(2)


if __name__ == '__main__':
    main()
