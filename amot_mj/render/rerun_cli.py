"""The commands' ``--rerun``: `check_cli` checks the path, the ports and rerun-sdk before any
work, `export` writes each recording as an ``.rrd`` (`amot_mj.render.rerun.write_rrd`) and may then
`serve` them in Rerun's web viewer on localhost (``rerun --serve-web``; both ports are tried
first); `stop_server` stops a served viewer with its children, `viewer_url` is its address."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from amot_mj.errors import UsageError
from amot_mj.render.rerun import check_rrd_path, import_rerun, write_rrd
from amot_mj.text import plural

__all__ = ["check_cli", "export", "serve", "stop_server", "viewer_url"]


def viewer_url(web_port: int = 9090, grpc_port: int = 9876) -> str:
    """The web viewer's address, connected to the served recordings."""
    return (f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}"
            "%2Fproxy")


def serve(paths, web_port: int = 9090, grpc_port: int = 9876, block: bool = True):
    """Serve the ``.rrd`` files in Rerun's web viewer on localhost (``rerun --serve-web``);
    blocks until interrupted unless ``block`` is False (then returns the process)."""
    import_rerun()
    for p in paths:
        if not Path(p).is_file():
            raise UsageError(f"cannot serve {p}: no such file")
    for flag, port in (("--web-port", web_port), ("--grpc-port", grpc_port)):
        _check_port_free(flag, port)  # the viewer itself may wait on a taken port for ever
    cmd = [sys.executable, "-m", "rerun", "--serve-web", "--bind", "127.0.0.1",
           "--web-viewer-port", str(web_port), "--port", str(grpc_port),
           *[str(p) for p in paths]]
    proc = subprocess.Popen(cmd, start_new_session=True)  # its own group: stopped as one
    print(f"serving {plural(len(paths), 'recording')}: open {viewer_url(web_port, grpc_port)} "
          "(Ctrl-C stops)", flush=True)
    if not block:
        return proc
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)  # a terminated script stops its server too
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)
        stop_server(proc)
    if rc != 0:
        raise UsageError(f"the Rerun web viewer stopped with exit status {rc} (see its log "
                         f"above); if port {web_port} or {grpc_port} is taken, pick others with "
                         "--web-port and --grpc-port")
    return rc


def _check_port_free(flag: str, port: int) -> None:
    """UsageError naming ``flag`` where ``port`` on 127.0.0.1 is taken (tried with a bind)."""
    import socket

    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", int(port)))
        except OSError as err:
            raise UsageError(f"port {port} is taken ({err.strerror or err}); pick another with "
                             f"{flag}") from None


def stop_server(proc) -> None:
    """Stop a server `serve` started (``python -m rerun`` runs the viewer binary as a child)."""
    import os
    import signal

    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def check_cli(web_port: int = 9090, grpc_port: int = 9876, path=None):
    """What the scripts check before any work: the output path, the ports, rerun-sdk itself."""
    if path is not None:
        check_rrd_path(path)
    for name, port in (("web-port", web_port), ("grpc-port", grpc_port)):
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise UsageError(f"--{name} {port!r} is out of range; allowed 1..65535")
    if web_port == grpc_port:
        raise UsageError(f"--web-port and --grpc-port are both {web_port}; give two ports")
    return import_rerun()


def export(items, images: bool = False, serve_after: bool = False, web_port: int = 9090,
           grpc_port: int = 9876, progress: bool = False) -> list[dict]:
    """The scripts' ``--rerun``: write each (recording, path) of ``items`` as an .rrd, print one
    line per file, then (``serve_after``) serve them all in the web viewer until interrupted."""
    out = []
    for rec, path in items:
        st = write_rrd(rec, path, images=images, progress=progress)
        print(f"wrote {st['path']}: {plural(st['rows'] - 1, 'step')}{' with images' if images else ''}, "
              f"{st['bytes'] / 2 ** 20:.2f} MiB in {st['seconds']:.2f} s", flush=True)
        out.append(st)
    if serve_after:
        serve([st["path"] for st in out], web_port=web_port, grpc_port=grpc_port)
    return out
