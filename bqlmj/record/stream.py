"""The stream: a run's recording to its file and a viewer (``Recording``, ``open_recording``,
``serve``), its properties, the sweep's live learning curves and their means."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import numpy as np

from bqlmj.record.recorder import MEAN_COLOURS

if TYPE_CHECKING:
    from typing import TypeAlias

    import rerun as rr

    from bqlmj.config import Config

    Stream: TypeAlias = "rr.RecordingStream | Recording"  # where a recording's calls go


def log_curve(rec: Stream, method: str, run: int, curve: Sequence[float] | np.ndarray) -> None:
    """A finished run's learning curve, its episodes' lengths in steps, one point per learning
    episode (the cart-pole: per trial) on the ``episode`` timeline, under
    ``curves/<method>/run_<k>``: logged as each run finishes, so a viewer watches the curves grow
    while the sweep learns."""
    import rerun as rr

    path = f"curves/{method}/run_{run:04d}"  # the legend names it run_<k>: no styling logged per run (3 ms
    steps = np.asarray(curve, dtype=np.float64)  # each, 6x the columns' cost, in the main process)
    rec.send_columns(
        path, [rr.TimeColumn("episode", sequence=np.arange(steps.size))], rr.Scalars.columns(scalars=steps)
    )


def properties(rec: Stream, doc: dict[str, Any]) -> None:
    """The recording's properties, shown by the viewer: what made it (task, physics, preset,
    variant, methods, runs, seed, the command, bqlmj's version and commit)."""
    import rerun as rr

    variant = doc.get("variant") or ""
    rec.send_recording_name(f"bqlmj {doc.get('task')} ({doc.get('physics')}), seed {doc.get('seed')}")
    rec.send_property(
        "run",
        rr.AnyValues(
            task=doc.get("task") or "",
            physics=doc.get("physics") or "",
            preset=doc.get("preset") or "",
            variant=variant.get("name", "") if isinstance(variant, dict) else variant,
            seed=int(doc.get("seed", 0)),
            runs=int(doc.get("runs", 0)),
            methods=", ".join(doc.get("config", {})),
            command=" ".join(doc["command"]) if isinstance(doc.get("command"), list) else str(doc.get("command", "")),
            version=str((doc.get("versions") or {}).get("bqlmj") or ""),
            commit=str(doc.get("commit") or ""),
        ),
    )


DEFAULT_VIEWER = "rerun+http://127.0.0.1:9876/proxy"  # where a local `rerun` viewer listens
_SERVERS: list = []


RECORDING_ID = __import__("uuid").uuid4().hex  # this process's recording: the served stream and the run's


class Recording:
    """The run's recording: a RecordingStream to the file and, for a viewer (``--connect``'s URL or
    this process's ``--serve`` server), a second one to it, both with the application id ``bqlmj``
    and this process's RECORDING_ID (one recording in the viewer). Every call (``log``,
    ``send_columns``, ``set_time``, ...) goes to both; ``flush`` and ``disconnect`` to the file's
    only, and ``close_viewer`` ends the viewer's without waiting on a viewer that never answers
    (Rerun's disconnect then blocks for good): the file never depends on the viewer."""

    def __init__(self, file: rr.RecordingStream, viewer: rr.RecordingStream | None = None) -> None:
        self.file, self.viewer = file, viewer
        self._streams = (file,) if viewer is None else (file, viewer)

    def __getattr__(self, name: str) -> Callable[..., Any]:
        calls = [getattr(s, name) for s in self._streams]

        def both(*args: Any, **kwargs: Any) -> Any:
            out = [c(*args, **kwargs) for c in calls]
            return out[0]

        return both

    def flush(self, timeout_sec: float = 1e38) -> None:
        self.file.flush(timeout_sec=timeout_sec)

    def disconnect(self) -> None:
        self.file.disconnect()

    def close_viewer(self, wait: float = 2.0) -> None:
        """Disconnect the viewer's stream in a thread of its own, waiting at most ``wait`` s."""
        import threading

        if self.viewer is not None:
            t = threading.Thread(target=self.viewer.disconnect, name="bqlmj-viewer-close", daemon=True)
            t.start()
            t.join(wait)


def open_recording(path: Path, connect: str | None = None, serve: str | None = None) -> Recording:
    """The run's Recording: to the file ``path`` and also, with ``connect``, to the viewer at that
    gRPC URL, and, with ``serve`` (``serve()``'s gRPC URL), to this process's gRPC server."""
    import rerun as rr

    file = rr.RecordingStream("bqlmj", recording_id=RECORDING_ID)
    file.set_sinks(rr.FileSink(str(path)))
    sinks = [rr.GrpcSink(url) for url in (connect, serve) if url]
    if not sinks:
        return Recording(file)
    viewer = rr.RecordingStream("bqlmj", recording_id=RECORDING_ID)
    viewer.set_sinks(*sinks)
    return Recording(file, viewer)


def _port_free(port: int) -> bool:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def serve(grpc_port: int, web_port: int) -> tuple[str, str]:
    """Host a gRPC server (``rr.serve_grpc``) and a web viewer (``rr.serve_web_viewer``) in this
    process, for as long as it lives: (the server's gRPC URL, the URL that opens the web viewer
    connected to it, ``http://127.0.0.1:WEB/?url=<gRPC URL>``, Rerun's form). ValueError, before
    anything starts, if a port is taken."""
    import urllib.parse

    import rerun as rr

    for name, port in (("--grpc-port", grpc_port), ("--web-port", web_port)):
        if not _port_free(port):
            raise ValueError(f"{name} {port} is in use (another viewer or server?); choose a free port")
    # The server lives as long as its stream. Its stream is the run's recording (same application
    # and recording id, RECORDING_ID): the viewer sees one recording, not an empty "server" one.
    _SERVERS.append(rr.RecordingStream("bqlmj", recording_id=RECORDING_ID))
    url = rr.serve_grpc(grpc_port=grpc_port, recording=_SERVERS[-1])
    rr.serve_web_viewer(web_port=web_port, open_browser=False)  # (connect_to is read only to open a browser)
    return url, f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(url, safe='')}"


def readable(path: Path) -> bool:
    """Whether ``path`` is a whole recording: its footer, written last, is there and opens.
    (Reading every chunk is no better a check: the Python reader refuses some large chunks
    that ``rerun rrd verify`` accepts.)"""
    import warnings

    import rerun.chunk

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "RRD file has no footer" is a warning
            rerun.chunk.RrdReader(str(path))
    except Exception:  # noqa: BLE001 -- any failure to open means not whole
        return False
    return True


def pairs(configs: Iterable[Config]) -> dict[str, list[str]]:
    """The sweep's methods by their base method (``Config.base_method``), each with its backward
    one: {"q": ["q", "bq-q"], ...}."""
    out: dict[str, list[str]] = {}
    for c in configs:
        out.setdefault(c.base_method, []).append(c.method)
    return out


def mean_path(cfg: Config, version: int) -> str:
    return f"curves/mean/{cfg.base_method}/{cfg.method}/v{version:03d}"


def log_mean(
    rec: Stream, cfg: Config, version: int, runs: int, band: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
) -> None:
    """The mean learning curve of ``runs`` finished runs of a method (its ``Config``) and its 25-75% band (three
    lines; ``band``: ``results.curve_band``'s) as version ``version`` of
    ``curves/mean/<base>/<method>``, beside its base or backward method; the version before it
    hidden. A time series cannot be overwritten (the viewer averages the values logged at one
    episode), so each update is an entity of its own and the earlier one is hidden by its style."""
    import rerun as rr

    episode, mean, lo, hi = band
    method, colour = cfg.method, MEAN_COLOURS[cfg.backward]
    if version:
        hidden = rr.SeriesLines(names=["superseded"] * 3, visible_series=[False] * 3)
        rec.log(mean_path(cfg, version - 1), hidden, static=True)
    path = mean_path(cfg, version)
    names = [f"{method}: mean of {runs} runs", f"{method}: 25%", f"{method}: 75%"]
    rec.log(path, rr.SeriesLines(names=names, colors=[colour, colour + (110,), colour + (110,)], widths=[2.5, 1, 1]),
            static=True)  # fmt: skip
    rec.send_columns(
        path, [rr.TimeColumn("episode", sequence=episode)], rr.Scalars.columns(scalars=np.c_[mean, lo, hi])
    )
