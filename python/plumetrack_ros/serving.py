"""What the ground station's servers (dashboard, Foxglove relay) share about where they listen,
and the loopback port that reaches a dashboard inside a private network namespace.

A demo's graph runs in a network namespace of its own (``scripts/netns.sh``: loopback only), so a
browser outside cannot reach a TCP port there. A Unix socket is a file, seen from both sides:
the dashboard serves on one (``plumetrack dashboard --unix PATH``) and :func:`forward`, started
outside, accepts on ``127.0.0.1:PORT`` and relays each connection to it byte for byte.

    python -m plumetrack_ros.serving forward --listen 127.0.0.1:8780 --unix runs/demo/dashboard.sock [--while-pid PID]
"""
from __future__ import annotations

import argparse
import asyncio
import ipaddress
import os
import signal
import sys
import threading
from collections.abc import Coroutine


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1); False for anything
    else, names included (a name could resolve to any interface)."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bind(prog: str, host: str, allow_remote: bool, risk: str) -> int | None:
    """The servers' rule for where they listen: loopback, or another address only with
    ``--allow-remote``, then with a warning naming ``risk``. An exit status when refused."""
    if is_loopback(host):
        return None
    if not allow_remote:
        print(f"{prog}: --host {host} is not loopback: {risk}; add --allow-remote if that is what you want", file=sys.stderr)
        return 2
    print(f"{prog}: WARNING: serving on {host}, not loopback: {risk}", file=sys.stderr, flush=True)
    return None


def interrupt_on_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread, whatever this process
    inherited: a non-interactive shell starts its background jobs with SIGINT ignored, and
    Python then leaves it ignored (launch scripts stop their processes with SIGINT). For start-up
    only: once a loop runs, use :func:`run_until_signalled` or :func:`stop_on_signals`, since a
    KeyboardInterrupt raised while a finaliser runs is printed and dropped ("Exception ignored
    in ..."), and the process then ignores the signal (seen: a dashboard killed 10 s after SIGINT)."""
    def stop(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


def stop_on_signals() -> threading.Event:
    """SIGINT and SIGTERM set the returned event, for a loop that checks it: a flag cannot be
    lost where an exception can."""
    stopped = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stopped.set())
    return stopped


def run_until_signalled(main: Coroutine) -> bool:
    """Runs ``main`` in a new event loop until it returns, or until SIGINT or SIGTERM cancels
    it; True if a signal did. The signals are the loop's own (``add_signal_handler``): they
    reach it through its wake-up pipe and act between callbacks, wherever the main thread was
    when one came, so none is lost and nothing half-done is interrupted."""
    async def until_signalled() -> bool:
        loop, task = asyncio.get_running_loop(), asyncio.current_task()
        got: list[int] = []

        def cancel(sig: int) -> None:
            got.append(sig)
            task.cancel()

        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, cancel, sig)
        try:
            await main
        except asyncio.CancelledError:
            if not got:
                raise
        return bool(got)

    return asyncio.run(until_signalled())


async def _pump(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while data := await reader.read(65536):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        writer.close()


async def forward(host: str, port: int, unix_path: str, while_pid: int | None = None, ready=None) -> None:
    """Relays every connection to ``host:port`` to the Unix socket ``unix_path``; returns when
    ``while_pid`` (if given) has ended."""
    async def relay(reader, writer):
        try:
            up_reader, up_writer = await asyncio.open_unix_connection(unix_path)
        except OSError as e:
            try:  # the request read first: closing on unread bytes would reset the connection
                await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 5.0)
            except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, asyncio.TimeoutError, ConnectionError):
                pass
            writer.write(b"HTTP/1.1 502 Bad Gateway\r\nContent-Type: text/plain\r\nConnection: close\r\n\r\n"
                         + f"plumetrack: the dashboard at {unix_path} is not up ({e.strerror})\n".encode())
            try:
                await writer.drain()
            except ConnectionError:
                pass
            writer.close()
            return
        await asyncio.gather(_pump(reader, up_writer), _pump(up_reader, writer))

    server = await asyncio.start_server(relay, host, port)
    if ready is not None:
        ready()
    async with server:
        while while_pid is None or _alive(while_pid):
            await asyncio.sleep(0.5)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m plumetrack_ros.serving", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="verb", required=True)
    f = sub.add_parser("forward", help="relay a loopback TCP port to a Unix socket")
    f.add_argument("--listen", default="127.0.0.1:8780", help="HOST:PORT, loopback (default 127.0.0.1:8780)")
    f.add_argument("--unix", required=True, help="the Unix socket to relay to")
    f.add_argument("--while-pid", type=int, help="stop when this process has ended")
    a = ap.parse_args(argv)
    interrupt_on_signals()
    host, _, port = a.listen.rpartition(":")
    if not is_loopback(host) or not port.isdigit():
        print(f"serving: --listen {a.listen}: a loopback HOST:PORT", file=sys.stderr)
        return 2
    try:
        run_until_signalled(forward(host, int(port), a.unix, a.while_pid,
                                    lambda: print(f"serving: 127.0.0.1:{port} -> {a.unix}", flush=True)))
    except OSError as e:
        print(f"serving: cannot listen on {a.listen}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
