#!/usr/bin/env python3
"""Load test for the IMC-PID dashboard: N concurrent real Bokeh sessions.

Each session behaves like a browser tab: GET the app page (creates the
server-side session and, behind nginx, the affinity cookie), open the
session's websocket with the page's token, PULL-DOC the document (a real
``bokeh.document.Document`` with Panel's models), then move the λ slider every
``--interval`` seconds.  The update latency of one change is the time from
sending the PATCH-DOC to receiving the server's PATCH-DOC that changes some
other model (the plots' ColumnDataSources, tables, ...), i.e. the server has
run the app's callbacks and its resulting document change has arrived.

Why not ``bokeh.client.pull_session`` + ``force_roundtrip()``: the stock client
discards server patches that arrive while it waits for a reply, and Panel runs
widget callbacks on the next tick, after the reply to ``force_roundtrip``
(measured: the effect of change k arrives during the round trip of change
k+1).  So this module speaks the same protocol with Bokeh's own Protocol /
Receiver / Document classes on one asyncio loop, and sees every patch.

Memory: RSS of the server process(es) (psutil) when idle, with all sessions
open, and after they are closed and Bokeh has discarded them, over several
waves; per-session memory = (open - idle) / sessions.

Examples (loopback only; the script starts the servers itself unless --url):
    python benchmarks/load_test.py --sessions 60 --duration 60 --replicas 1
    python benchmarks/load_test.py --sessions 60 --replicas 2 --json out.json
    python benchmarks/load_test.py --url http://127.0.0.1:5006/app --server-pids 1234

The λ-slider lookup is in ONE place: ``find_lambda_slider`` / ``set_lambda``.
This module is also the helper library of tests/deploy/ (Cluster, Nginx, LambdaSession).
"""
from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import random
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

REPO = Path(__file__).resolve().parent.parent
ENTRYPOINT = REPO / "deploy" / "entrypoint.sh"
NGINX_TEMPLATE = REPO / "deploy" / "nginx.conf"
DEFAULT_APP = REPO / "app" / "app.py"
LAMBDA_CSS_CLASS = "imc-lam"
LAMBDA_CHAR = "λ"


# ----------------------------------------------------------------------------
# The λ slider: the ONE place that knows how to find it and change it.
# ----------------------------------------------------------------------------

def find_lambda_slider(doc):
    """Return the Bokeh model of the app's λ slider in a (client-side) Document.

    Order: a model with css class ``imc-lam`` (a Panel FloatSlider is a Bokeh
    ``Slider``; an EditableFloatSlider is a Column holding a Spinner and a
    Slider: take the Slider), then a Slider whose title contains "λ", then the
    only Slider of the document.  Adapt here if the app changes.
    """
    from bokeh.models import Slider

    def is_numeric_slider(m):  # a bokeh Slider, or a LiteModel of one (thin client)
        return ((isinstance(m, Slider) or getattr(m, "__view_model__", None) == "Slider")
                and isinstance(m.value, (int, float)))

    models = list(doc.models)
    for m in models:
        if LAMBDA_CSS_CLASS in (getattr(m, "css_classes", None) or []):
            if is_numeric_slider(m):
                return m
            inner = [r for r in m.references() if is_numeric_slider(r)]
            if inner:
                return inner[0]
    titled = [m for m in models if is_numeric_slider(m) and LAMBDA_CHAR in (m.title or "")]
    if titled:
        return titled[0]
    sliders = [m for m in models if is_numeric_slider(m)]
    if len(sliders) == 1:
        return sliders[0]
    raise LookupError(f"no λ slider in the document ({len(sliders)} sliders, none marked)")


_LAMBDA_START: dict[str, float] = {}


def set_lambda(doc, value=None, rng=random):
    """Move the λ slider like a browser does (``value`` and ``value_throttled``).

    Without ``value``, picks a new value on the slider's step between the
    app's initial λ and the slider's end: a larger λ (slower, more robust loop)
    is always admissible, a smaller one can be refused by a rule's minimum and
    then only an error message changes.  Returns ``(model, new_value)``; the
    caller's document change callbacks see the resulting ModelChangedEvents.
    """
    m = find_lambda_slider(doc)
    if value is None:
        lo0 = _LAMBDA_START.setdefault(m.id, float(m.value))
        lo, hi = max(float(m.start), lo0), float(m.end)
        step = float(m.step or (hi - lo) / 100)
        v = float(m.value)
        for _ in range(20):
            v = lo + (hi - lo) * rng.uniform(0.0, 0.6)
            v = round(round((v - float(m.start)) / step) * step + float(m.start), 10)
            if abs(v - float(m.value)) >= step / 2 and lo <= v <= hi:
                break
        value = v
    m.value = value
    # value_throttled is read-only in Python; set it the way a patch from the
    # browser would, so apps that watch value_throttled react as well.
    if "value_throttled" in m.properties():
        m.set_from_json("value_throttled", value)
    return m, value


class LiteModel:
    """A model of a document kept as its JSON (thin client): enough for
    find_lambda_slider/set_lambda, without building Bokeh models.  Setting
    an attribute records a ModelChanged event for the server."""

    DEFAULTS = {"css_classes": [], "title": "", "step": 1, "value": None, "start": None, "end": None}

    def __init__(self, doc, rep):
        object.__setattr__(self, "_doc", doc)
        object.__setattr__(self, "id", rep["id"])
        object.__setattr__(self, "__view_model__", rep.get("name", ""))
        object.__setattr__(self, "_attrs", rep.get("attributes", {}) or {})

    def __getattr__(self, name):
        if name in self._attrs:
            return self._attrs[name]
        if name in self.DEFAULTS:
            return self.DEFAULTS[name]
        raise AttributeError(name)

    def __setattr__(self, name, value):
        self.set_from_json(name, value)

    def set_from_json(self, name, value):
        self._attrs[name] = value
        self._doc.outbox.append({"kind": "ModelChanged", "model": {"id": self.id}, "attr": name, "new": value})

    def properties(self):
        extra = {"value", "value_throttled"} if self.__view_model__ == "Slider" else set()
        return set(self._attrs) | extra

    def references(self):
        seen, todo = {}, [self._attrs]
        while todo:
            x = todo.pop()
            if isinstance(x, dict):
                if "id" in x and x["id"] in self._doc.by_id and x["id"] not in seen and x["id"] != self.id:
                    m = self._doc.by_id[x["id"]]
                    seen[m.id] = m
                    todo.append(m._attrs)
                todo.extend(v for k, v in x.items() if k != "id")
            elif isinstance(x, list):
                todo.extend(x)
        return list(seen.values())


class LiteDoc:
    """The models of a PULL-DOC-REPLY as LiteModels (see LiteModel)."""

    def __init__(self, doc_json):
        self.by_id: dict[str, LiteModel] = {}
        self.outbox: list = []
        todo = [doc_json.get("roots", [])]
        while todo:
            x = todo.pop()
            if isinstance(x, dict):
                if x.get("type") == "object" and "id" in x:
                    self.by_id.setdefault(x["id"], LiteModel(self, x))
                todo.extend(x.values())
            elif isinstance(x, list):
                todo.extend(x)

    @property
    def models(self):
        return list(self.by_id.values())

    def get_model_by_id(self, mid):
        return self.by_id.get(mid)


# ----------------------------------------------------------------------------
# Protocol-level Bokeh session (asyncio)
# ----------------------------------------------------------------------------

class SessionError(Exception):
    pass


_MODELS_LOADED = False


def load_panel_models() -> None:
    """Import every Bokeh model module of Panel: documents may hold models (KaTeX, ...)
    that ``import panel.models`` alone does not register, and the client must know them."""
    global _MODELS_LOADED
    if _MODELS_LOADED:
        return
    import importlib
    import pkgutil

    import panel.models
    for mod in pkgutil.iter_modules(panel.models.__path__):
        with contextlib.suppress(Exception):
            importlib.import_module(f"panel.models.{mod.name}")
    _MODELS_LOADED = True


def _resolving_types(fn):
    """Call fn(); on "can't resolve type 'pkg.mod.Name'" import pkg.mod and retry."""
    import importlib

    from bokeh.core.serialization import DeserializationError
    tried = set()
    while True:
        try:
            return fn()
        except DeserializationError as e:
            m = re.search(r"can't resolve type '([\w.]+)\.\w+'", str(e))
            if not m or m.group(1) in tried:
                raise
            tried.add(m.group(1))
            try:
                importlib.import_module(m.group(1))
            except ImportError:
                raise e from None


TOKEN_RE = re.compile(r'"token"\s*:\s*"([A-Za-z0-9_\-.=]+)"')


def _ws_url(app_url: str) -> str:
    parts = urlsplit(app_url)
    scheme = {"http": "ws", "https": "wss"}[parts.scheme]
    return urlunsplit((scheme, parts.netloc, parts.path.rstrip("/") + "/ws", "", ""))


class LambdaSession:
    """One browser-like session of a Panel app.

    ``open()``: GET the page (unless ``browser_like=False``, then a signed
    session id is made from ``secret_key`` like ``pull_session`` does),
    websocket, ACK, PULL-DOC, and the ``document_ready`` event a browser sends.
    ``change_lambda()``: returns the latency in seconds until the server's resulting
    patch of a ColumnDataSource (the plots) arrived.  Every wait is bounded.
    """

    def __init__(self, app_url: str, *, browser_like: bool = True, secret_key: str | None = None,
                 timeout: float = 10.0, max_message_size: int = 20 * 1024 * 1024,
                 origin: str | None = None, document_ready: bool = True, thin: bool = False):
        self.app_url = app_url
        self.document_ready = document_ready
        self.thin = thin
        self.browser_like = browser_like
        self.secret_key = secret_key or os.environ.get("BOKEH_SECRET_KEY")
        self.timeout = timeout
        self.max_message_size = max_message_size
        parts = urlsplit(app_url)
        self.origin = origin if origin is not None else f"{parts.scheme}://{parts.netloc}"
        self.cookies: dict[str, str] = {}
        self.page_upstream: str | None = None
        self.ws_upstream: str | None = None
        self.session_id: str | None = None
        self.doc = None
        self.slider_id: str | None = None
        self.closed = asyncio.Event()
        self.close_code: int | None = None
        self.errors: list[str] = []
        self.server_patches = 0
        self._ws = None
        self._conn = None
        self._reader: asyncio.Task | None = None
        self._replies: dict[str, asyncio.Future] = {}
        self._outbox: list = []
        self._effect: asyncio.Event | None = None
        self._effect_hit = False
        self._cds_ids: set = set()
        self._last_patch = time.monotonic()

    # -- connection -----------------------------------------------------------
    async def open(self) -> LambdaSession:
        from bokeh.document import Document
        from bokeh.protocol import Protocol
        from tornado.httpclient import AsyncHTTPClient, HTTPRequest
        from tornado.websocket import websocket_connect

        load_panel_models()
        self._protocol = Protocol()
        if self.browser_like:
            hdrs = {"Accept": "text/html"}
            if self.cookies:  # a returning browser sends its cookies (e.g. imc_affinity)
                hdrs["Cookie"] = "; ".join(f"{k}={v}" for k, v in self.cookies.items())
            req = HTTPRequest(self.app_url, connect_timeout=self.timeout, request_timeout=self.timeout,
                              follow_redirects=False, headers=hdrs)
            resp = await AsyncHTTPClient().fetch(req, raise_error=False)
            if resp.code != 200:
                raise SessionError(f"GET {self.app_url} -> {resp.code} {resp.reason}")
            self._take_cookies(resp.headers.get_list("Set-Cookie"))
            self.page_upstream = _last_upstream(resp.headers.get("X-Imc-Upstream"))
            mt = TOKEN_RE.search(resp.body.decode("utf-8", "replace"))
            if not mt:
                raise SessionError("no session token in the app page")
            token = mt.group(1)
            from bokeh.util.token import get_session_id
            self.session_id = get_session_id(token)
        else:
            from bokeh.util.token import generate_jwt_token, generate_session_id
            key = self.secret_key.encode() if self.secret_key else None
            self.session_id = generate_session_id(secret_key=key, signed=key is not None)
            token = generate_jwt_token(self.session_id, secret_key=key, signed=key is not None)

        headers = {}
        if self.origin:
            headers["Origin"] = self.origin
        if self.cookies:
            headers["Cookie"] = "; ".join(f"{k}={v}" for k, v in self.cookies.items())
        wsreq = HTTPRequest(_ws_url(self.app_url), headers=headers,
                            connect_timeout=self.timeout, request_timeout=self.timeout)
        try:
            self._conn = await asyncio.wait_for(
                websocket_connect(wsreq, subprotocols=["bokeh", token],
                                  max_message_size=self.max_message_size), self.timeout)
        except Exception as e:
            raise SessionError(f"websocket connect failed: {e!r}") from e
        # Browsers (Chromium, Firefox) set TCP_NODELAY on their sockets; do the same so
        # that Nagle's algorithm does not delay Bokeh's multi-frame messages.
        self._conn.protocol.set_nodelay(True)
        self.ws_upstream = _last_upstream(self._conn.headers.get("X-Imc-Upstream"))
        from bokeh.client.websocket import WebSocketClientConnectionWrapper
        self._ws = WebSocketClientConnectionWrapper(self._conn)
        from bokeh.protocol.receiver import Receiver
        self._receiver = Receiver(self._protocol)

        ack = await asyncio.wait_for(self._pop_message(), self.timeout)
        if ack is None or ack.msgtype != "ACK":
            raise SessionError(f"expected ACK, got {ack!r} (close code {self._conn.close_code})")
        self._reader = asyncio.ensure_future(self._read_loop())
        reply = await self.request(self._protocol.create("PULL-DOC-REQ"))
        if reply.msgtype != "PULL-DOC-REPLY":
            raise SessionError(f"PULL-DOC failed: {reply.msgtype} {reply.content}")
        if self.thin:
            self.doc = LiteDoc(reply.content["doc"])
            self._outbox = self.doc.outbox
        else:
            self.doc = Document()
            _resolving_types(lambda: reply.push_to_document(self.doc))
            self.doc.on_change(self._on_local_change)
        if self.document_ready:
            await self.send_document_ready()
        return self

    async def send_document_ready(self, settle: float = 0.3):
        """Tell the server the page has rendered, as BokehJS does after loading the document
        (Panel runs its ``pn.state.onload`` callbacks then: apps that defer work until the
        page is shown do nothing for a client that never sends it).  Then wait until the
        patches that this triggers have stopped for ``settle`` seconds (bounded by timeout)."""
        import uuid
        msgid = uuid.uuid4().hex
        fut = asyncio.get_running_loop().create_future()
        self._replies[msgid] = fut
        content = {"events": [{"kind": "MessageSent", "msg_type": "bokeh_event",
                               "msg_data": {"type": "event", "name": "document_ready", "values": {"type": "map"}}}]}
        await self.send_frames("PATCH-DOC", content, msgid)
        await asyncio.wait_for(fut, self.timeout)
        await self.settle(settle)

    async def settle(self, quiet: float = 0.3):
        """Wait until no server patch arrived for ``quiet`` seconds (bounded by timeout)."""
        deadline = time.monotonic() + self.timeout
        await asyncio.sleep(quiet / 3)
        while time.monotonic() < deadline and time.monotonic() - self._last_patch < quiet:
            await asyncio.sleep(quiet / 3)

    def _take_cookies(self, set_cookie_headers):
        for h in set_cookie_headers:
            c = SimpleCookie()
            with contextlib.suppress(Exception):
                c.load(h)
            for k, morsel in c.items():
                self.cookies[k] = morsel.value

    async def _pop_message(self):
        while True:
            fragment = await self._ws.read_message()
            if fragment is None:
                self.close_code = self._conn.close_code
                return None
            msg = await self._receiver.consume(fragment)
            if msg is not None:
                return msg

    async def _read_loop(self):
        try:
            while True:
                msg = await self._pop_message()
                if msg is None:
                    break
                reqid = msg.header.get("reqid")
                if reqid and reqid in self._replies:
                    fut = self._replies.pop(reqid)
                    if not fut.done():
                        fut.set_result(msg)
                    continue
                if msg.msgtype == "PATCH-DOC":
                    self.server_patches += 1
                    self._last_patch = time.monotonic()
                    touched = {ev.get("model", {}).get("id") for ev in msg.content.get("events", [])}
                    if not self.thin:
                        try:
                            _resolving_types(lambda: msg.apply_to_document(self.doc, self))  # noqa: B023
                        except Exception as e:  # a patch we cannot apply is an error of the run
                            self.errors.append(f"apply patch: {e!r}")
                    if self._effect is not None and self._is_effect(touched):
                        self._effect_hit = True
                        self._effect.set()
                elif msg.msgtype == "ERROR":
                    self.errors.append(f"server ERROR: {msg.content.get('text')}")
        except Exception as e:
            self.errors.append(f"reader: {e!r}")
        finally:
            for fut in self._replies.values():
                if not fut.done():
                    fut.set_exception(SessionError("connection closed"))
            self._replies.clear()
            if self._effect is not None:
                self._effect.set()
            self.closed.set()

    def _is_effect(self, touched: set) -> bool:
        """The server's reaction to a λ change: a patch of a ColumnDataSource (the plots);
        for an app without any, a patch of any model other than the λ slider."""
        if self._cds_ids:
            return bool(touched & self._cds_ids)
        return bool(touched - {self.slider_id, None})

    def _on_local_change(self, event):
        if getattr(event, "setter", None) is self:
            return  # applied from the server: do not echo
        self._outbox.append(event)

    async def send(self, msg):
        if self.closed.is_set():
            raise SessionError("connection closed")
        await msg.send(self._ws)

    async def request(self, msg, timeout: float | None = None):
        fut = asyncio.get_running_loop().create_future()
        self._replies[msg.header["msgid"]] = fut
        await self.send(msg)
        return await asyncio.wait_for(fut, timeout or self.timeout)

    async def flush(self):
        events = list(self._outbox)
        self._outbox.clear()
        if not events:
            return None
        if isinstance(events[0], dict):  # thin client: raw ModelChanged events
            await self.send_frames("PATCH-DOC", {"events": events})
            return None
        msg = self._protocol.create("PATCH-DOC", events)
        await self.send(msg)
        return msg

    async def send_frames(self, msgtype: str, content: dict, msgid: str | None = None) -> str:
        """Send a Bokeh message from raw JSON (header, metadata, content frames)."""
        import uuid
        msgid = msgid or uuid.uuid4().hex
        if self.closed.is_set():
            raise SessionError("connection closed")
        for frame in (json.dumps({"msgid": msgid, "msgtype": msgtype}), "{}", json.dumps(content)):
            await self._ws.write_message(frame)
        return msgid

    # -- the measured operation ---------------------------------------------
    async def change_lambda(self, value=None) -> float:
        """Move λ; return seconds until the server's resulting patch arrived."""
        from bokeh.models import ColumnDataSource
        model, _ = set_lambda(self.doc, value)
        self.slider_id = model.id
        self._cds_ids = {m.id for m in self.doc.models if isinstance(m, ColumnDataSource)
                         or getattr(m, "__view_model__", None) == "ColumnDataSource"}
        self._effect = asyncio.Event()
        self._effect_hit = False
        t0 = time.perf_counter()
        await self.flush()
        try:
            await asyncio.wait_for(self._effect.wait(), self.timeout)
        except asyncio.TimeoutError:
            raise SessionError(f"no server update within {self.timeout:.0f} s") from None
        finally:
            self._effect = None
        if not self._effect_hit:
            raise SessionError(f"connection closed (code {self.close_code})")
        return time.perf_counter() - t0

    async def roundtrip(self) -> float:
        """SERVER-INFO-REQ round trip (what bokeh.client's force_roundtrip does)."""
        t0 = time.perf_counter()
        reply = await self.request(self._protocol.create("SERVER-INFO-REQ"))
        if reply.msgtype != "SERVER-INFO-REPLY":
            raise SessionError(f"unexpected reply {reply.msgtype}")
        return time.perf_counter() - t0

    async def pull_server_doc(self):
        """A fresh copy of the server-side document of THIS session (PULL-DOC)."""
        from bokeh.document import Document
        reply = await self.request(self._protocol.create("PULL-DOC-REQ"))
        d = Document()
        _resolving_types(lambda: reply.push_to_document(d))
        return d

    async def send_raw(self, payload: str | bytes, binary: bool = False):
        await self._ws.write_message(payload, binary=binary)

    async def close(self):
        if self._conn is not None and not self.closed.is_set():
            self._conn.close(1000, "done")
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.closed.wait(), 3)
        if self._reader is not None and not self._reader.done():
            self._reader.cancel()
            with contextlib.suppress(BaseException):
                await self._reader


def _last_upstream(v: str | None) -> str | None:
    if not v:
        return None
    return v.split(",")[-1].strip() or None


def cds_snapshot(doc) -> dict:
    """{cds_id: {column: list}} of every ColumnDataSource, for comparisons."""
    from bokeh.models import ColumnDataSource
    def norm(x):
        if isinstance(x, (int, float)):
            return "nan" if x != x else round(float(x), 12)
        return repr(x)

    out = {}
    for m in doc.models:
        if isinstance(m, ColumnDataSource):
            out[m.id] = {k: [norm(x) for x in list(v)] if hasattr(v, "__len__") and not isinstance(v, str)
                         else norm(v) for k, v in m.data.items()}
    return out


# ----------------------------------------------------------------------------
# Local servers: replicas via deploy/entrypoint.sh, nginx from deploy/nginx.conf
# ----------------------------------------------------------------------------

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http_get(url: str, timeout: float = 5.0) -> tuple[int, bytes, dict]:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, r.read(), dict(r.headers)
    except urllib.error.HTTPError as e:
        return e.code, e.read() if e.fp else b"", dict(e.headers or {})


def wait_http(url: str, timeout: float, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"process exited with {proc.returncode} while waiting for {url}")
        try:
            code, _, _ = http_get(url, timeout=2)
            if code == 200:
                return
            last = code
        except Exception as e:
            last = e
        time.sleep(0.2)
    raise TimeoutError(f"{url} not ready after {timeout:.0f} s (last: {last!r})")


def find_panel_bin() -> str:
    cand = Path(sys.executable).parent / "panel"
    return str(cand) if cand.exists() else (shutil.which("panel") or "panel")


@dataclass
class Replica:
    port: int
    proc: subprocess.Popen
    log: Path

    @property
    def addr(self) -> str:
        return f"127.0.0.1:{self.port}"

    def rss(self) -> int:
        return proc_tree_stats([self.proc.pid])[0]

    def cpu(self) -> float:
        return proc_tree_stats([self.proc.pid])[1]

    def alive(self) -> bool:
        return self.proc.poll() is None


def proc_tree_stats(pids) -> tuple[int, float]:
    """(RSS bytes, CPU seconds) of processes and their children."""
    import psutil
    rss, cpu = 0, 0.0
    for pid in pids:
        try:
            p = psutil.Process(pid)
            for q in [p, *p.children(recursive=True)]:
                with contextlib.suppress(psutil.NoSuchProcess):
                    rss += q.memory_info().rss
                    t = q.cpu_times()
                    cpu += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return rss, cpu


def ensure_debian_package(binary: str, package: str) -> str:
    """Path of ``binary``; apt-get installs ``package`` when missing (as root)."""
    path = shutil.which(binary) or (f"/usr/sbin/{binary}" if Path(f"/usr/sbin/{binary}").exists() else None)
    if path:
        return path
    if os.geteuid() != 0:
        raise RuntimeError(f"{binary} not found; install the Debian package {package}")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    r = subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", package], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    if r.returncode != 0:
        subprocess.run(["apt-get", "update"], env=env, stdout=subprocess.DEVNULL, timeout=300)
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", package], env=env,
                       check=True, stdout=subprocess.DEVNULL, timeout=600)
    return shutil.which(binary) or f"/usr/sbin/{binary}"


def render_nginx_conf(listen_port: int, upstreams: list[str], run_dir: Path,
                      template: Path = NGINX_TEMPLATE, debug_headers: bool = True,
                      fail_timeout: str = "10s") -> str:
    """deploy/nginx.conf for a local run: 127.0.0.1 only, paths under run_dir."""
    text = template.read_text()
    begin, end = "# BEGIN imc-upstream-servers", "# END imc-upstream-servers"
    if begin not in text or end not in text or "# @imc-listen" not in text:
        raise ValueError("deploy/nginx.conf lost its render markers")
    pre, rest = text.split(begin, 1)
    _, post = rest.split(end, 1)
    servers = "".join(f"        server {u} max_fails=1 fail_timeout={fail_timeout};\n" for u in upstreams)
    text = pre + begin + "\n" + servers + "        " + end + post
    text = re.sub(r"^\s*listen\s+[^;]+;\s*# @imc-listen.*$", f"        listen 127.0.0.1:{listen_port};",
                  text, flags=re.M)
    text = text.replace("/tmp/nginx", str(run_dir))
    text = text.replace("error_log stderr warn;", f"error_log {run_dir}/error.log warn;")
    if debug_headers:
        text = text.replace("# @imc-debug-headers", "add_header X-Imc-Upstream $upstream_addr always;")
    if not Path("/etc/nginx/mime.types").exists():
        text = text.replace("include /etc/nginx/mime.types;", "")
    return text


class Nginx:
    def __init__(self, upstreams: list[str], run_dir: Path, port: int | None = None, **render_kw):
        self.port = port or free_port()
        self.run_dir = run_dir
        self.upstreams = upstreams
        self.render_kw = render_kw
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 20):
        binary = ensure_debian_package("nginx", "nginx")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        os.chmod(self.run_dir, 0o755)
        conf = self.run_dir / "nginx.conf"
        conf.write_text(render_nginx_conf(self.port, self.upstreams, self.run_dir, **self.render_kw))
        test = subprocess.run([binary, "-t", "-c", str(conf), "-p", str(self.run_dir)],
                              capture_output=True, text=True, timeout=30)
        if test.returncode != 0:
            raise RuntimeError(f"nginx -t failed:\n{test.stderr}")
        with open(self.run_dir / "stderr.log", "wb") as err:
            self.proc = subprocess.Popen([binary, "-c", str(conf), "-p", str(self.run_dir), "-g", "daemon off;"],
                                         stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"nginx exited: {(self.run_dir / 'error.log').read_text(errors='replace')}")
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", self.port), 1):
                return self
            time.sleep(0.1)
        raise TimeoutError("nginx did not start listening")

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)   # fast shutdown (SIGQUIT would wait for websockets)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


class Cluster:
    """N replicas started through deploy/entrypoint.sh (the container's entry
    point, so the same production flags), and nginx in front when N > 1 or
    ``nginx=True``.  Everything on 127.0.0.1, everything torn down in stop()."""

    def __init__(self, app: Path, replicas: int = 1, nginx: bool | None = None,
                 env: dict[str, str] | None = None, run_dir: Path | None = None,
                 secret_key: str | None = None, ready_timeout: float = 90):
        self.app = Path(app)
        self.n = replicas
        self.use_nginx = (replicas > 1) if nginx is None else nginx
        self.extra_env = env or {}
        self._own_dir = run_dir is None
        self.run_dir = Path(run_dir or tempfile.mkdtemp(prefix="imc-cluster-"))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.secret_key = secret_key or __import__("secrets").token_urlsafe(48)
        self.ready_timeout = ready_timeout
        self.replicas: list[Replica] = []
        self.nginx: Nginx | None = None

    @property
    def front_port(self) -> int:
        return self.nginx.port if self.nginx else self.replicas[0].port

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.front_port}/app"

    def base(self) -> str:
        return f"http://127.0.0.1:{self.front_port}"

    def start(self) -> Cluster:
        try:
            ports = [free_port() for _ in range(self.n)]
            front = free_port() if self.use_nginx else ports[0]
            origins = f"127.0.0.1:{front} localhost:{front}"
            for port in ports:
                self.replicas.append(self._start_replica(port, origins))
            for r in self.replicas:
                wait_http(f"http://{r.addr}/liveness", self.ready_timeout, r.proc)
            if self.use_nginx:
                self.nginx = Nginx([r.addr for r in self.replicas], self.run_dir / "nginx", port=front).start()
                wait_http(self.base() + "/liveness", 20)
            return self
        except BaseException:
            self.stop()
            raise

    def _start_replica(self, port: int, origins: str) -> Replica:
        env = dict(os.environ)
        env.update({
            "IMC_APP": str(self.app), "IMC_ADDRESS": "127.0.0.1", "IMC_PORT": str(port),
            "IMC_ALLOW_WS_ORIGIN": origins, "BOKEH_SECRET_KEY": self.secret_key,
            "IMC_PANEL": find_panel_bin(), "IMC_PYTHON": sys.executable,
            "IMC_USE_XHEADERS": "1" if self.use_nginx else "0",
            "PATH": f"{Path(sys.executable).parent}:{env.get('PATH', '')}",
        })
        env.update(self.extra_env)
        log = self.run_dir / f"replica-{port}.log"
        with open(log, "wb") as out:
            proc = subprocess.Popen(["bash", str(ENTRYPOINT)], env=env, stdout=out, stderr=subprocess.STDOUT,
                                    cwd=str(self.app.parent), start_new_session=True)
        return Replica(port, proc, log)

    def kill(self, i: int, sig=signal.SIGKILL):
        r = self.replicas[i]
        with contextlib.suppress(ProcessLookupError):
            os.killpg(r.proc.pid, sig)
        r.proc.wait(10)

    def rss(self) -> int:
        return sum(r.rss() for r in self.replicas if r.alive())

    def cpu(self) -> float:
        return sum(r.cpu() for r in self.replicas if r.alive())

    def stop(self):
        if self.nginx:
            self.nginx.stop()
        for r in self.replicas:
            if r.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(r.proc.pid, signal.SIGTERM)
        for r in self.replicas:
            try:
                r.proc.wait(10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(r.proc.pid, signal.SIGKILL)
                r.proc.wait(5)
        if self._own_dir:
            shutil.rmtree(self.run_dir, ignore_errors=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


# ----------------------------------------------------------------------------
# The load test
# ----------------------------------------------------------------------------

@dataclass
class WaveResult:
    wave: int
    sessions: int
    opened: int
    changes: int = 0
    latencies_ms: list = field(default_factory=list)
    #: (seconds since the change phase began, latency ms) per change: where in time the tail is
    timeline: list = field(default_factory=list)
    errors: list = field(default_factory=list)
    rss_before: int = 0
    rss_open: int = 0
    rss_peak: int = 0
    rss_after: int = 0
    open_s: float = 0.0
    per_upstream: dict = field(default_factory=dict)
    affinity_mismatch: int = 0
    server_cpu_s: float = 0.0
    client_cpu_s: float = 0.0
    machine_cpu_s: float = 0.0

    def pct(self, q):
        if not self.latencies_ms:
            return float("nan")
        s = sorted(self.latencies_ms)
        return s[min(len(s) - 1, max(0, int(round(q / 100 * (len(s) - 1)))))]


def _worst_window(timeline: list, width: float) -> dict | None:
    """The ``width``-second window of the change phase with the highest p95 latency (where a stall was)."""
    if not timeline:
        return None
    buckets: dict[int, list[float]] = {}
    for t, lat in timeline:
        buckets.setdefault(int(t // width), []).append(lat)
    key = max(buckets, key=lambda k: sorted(buckets[k])[int(0.95 * (len(buckets[k]) - 1))])
    lats = sorted(buckets[key])
    return {"from_s": key * width, "to_s": (key + 1) * width, "changes": len(lats),
            "p95_ms": lats[int(0.95 * (len(lats) - 1))]}


async def _open_sessions(url, n, concurrency, timeout, browser_like, secret_key, errors, thin=True,
                         open_timeout=60.0):
    sem = asyncio.Semaphore(concurrency)

    async def one(i):
        async with sem:
            s = LambdaSession(url, timeout=open_timeout, browser_like=browser_like, secret_key=secret_key, thin=thin)
            try:
                await s.open()
                s.timeout = timeout
                return s
            except Exception as e:
                errors.append(f"open: {e!r}")
                await s.close()
                return None

    got = await asyncio.gather(*(one(i) for i in range(n)))
    return [s for s in got if s is not None]


async def run_wave(wave: int, url: str, args, rss_fn, secret_key: str | None, cpu_fn=lambda: 0.0) -> WaveResult:
    res = WaveResult(wave=wave, sessions=args.sessions, opened=0)
    res.rss_before = rss_fn()
    t0 = time.perf_counter()
    sessions = await _open_sessions(url, args.sessions, args.open_concurrency, args.timeout,
                                    not args.direct, secret_key, res.errors, thin=not args.full_doc,
                                    open_timeout=args.open_timeout)
    res.open_s = time.perf_counter() - t0
    res.opened = len(sessions)
    for s in sessions:
        key = s.ws_upstream or "direct"
        res.per_upstream[key] = res.per_upstream.get(key, 0) + 1
        if s.page_upstream and s.ws_upstream and s.page_upstream != s.ws_upstream:
            res.affinity_mismatch += 1
    await asyncio.sleep(0.5)
    res.rss_open = rss_fn()
    res.rss_peak = res.rss_open
    cpu0, ccpu0, mcpu0 = cpu_fn(), time.process_time(), _machine_busy_cpu()
    phase_start = time.monotonic()
    stop_at = phase_start + args.duration

    async def driver(s: LambdaSession):
        await asyncio.sleep(random.uniform(0, args.interval))
        while time.monotonic() < stop_at:
            t_next = time.monotonic() + args.interval
            try:
                lat = await s.change_lambda()
                res.latencies_ms.append(lat * 1e3)
                res.timeline.append((round(time.monotonic() - phase_start, 2), round(lat * 1e3, 1)))
                res.changes += 1
            except Exception as e:
                res.errors.append(f"change: {e}")
                res.changes += 1
                if s.closed.is_set():
                    return
            await asyncio.sleep(max(0.0, t_next - time.monotonic()))

    async def sampler():
        while time.monotonic() < stop_at:
            res.rss_peak = max(res.rss_peak, rss_fn())
            await asyncio.sleep(1)

    await asyncio.gather(sampler(), *(driver(s) for s in sessions))
    res.server_cpu_s = cpu_fn() - cpu0
    res.client_cpu_s = time.process_time() - ccpu0
    res.machine_cpu_s = _machine_busy_cpu() - mcpu0
    for s in sessions:
        res.errors.extend(s.errors)
    await asyncio.gather(*(s.close() for s in sessions))
    # Wait for the server to discard the sessions (unused-session cleanup), for its
    # memory trim (deploy/server_setup.py, every 10 s after a discard) and to settle.
    deadline = time.monotonic() + max(args.settle, args.settle_min)
    prev = None
    await asyncio.sleep(args.settle_min)
    while time.monotonic() < deadline:
        cur = rss_fn()
        if prev is not None and abs(cur - prev) < 0.002 * max(prev, 1):
            break
        prev = cur
        await asyncio.sleep(1)
    res.rss_after = rss_fn()
    return res


def _machine_busy_cpu() -> float:
    """Busy CPU seconds of the whole machine (to see other load sharing the cores)."""
    import psutil
    t = psutil.cpu_times()
    return t.user + t.system + getattr(t, "nice", 0) + getattr(t, "irq", 0) + getattr(t, "softirq", 0)


def _mb(b):
    return b / 2**20


def summarize(results: list[WaveResult], idle_fresh: int, idle: int, args, extra: dict) -> dict:
    all_lat = [x for r in results for x in r.latencies_ms]
    total_changes = sum(r.changes for r in results)
    total_errors = sum(len(r.errors) for r in results)
    s = sorted(all_lat)

    def pct(q):
        return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))] if s else float("nan")

    waves = []
    for r in results:
        per_session = (r.rss_open - r.rss_before) / max(r.opened, 1)
        per_session_peak = (r.rss_peak - r.rss_before) / max(r.opened, 1)
        waves.append({
            "wave": r.wave, "sessions": r.sessions, "opened": r.opened, "open_s": round(r.open_s, 2),
            "changes": r.changes, "errors": len(r.errors), "error_samples": r.errors[:5],
            "p50_ms": round(r.pct(50), 1), "p95_ms": round(r.pct(95), 1),
            "max_ms": round(max(r.latencies_ms or [float("nan")]), 1),
            "rss_before_mb": round(_mb(r.rss_before), 1), "rss_open_mb": round(_mb(r.rss_open), 1),
            "rss_peak_mb": round(_mb(r.rss_peak), 1), "rss_after_mb": round(_mb(r.rss_after), 1),
            "mb_per_session": round(_mb(per_session), 2), "mb_per_session_peak": round(_mb(per_session_peak), 2),
            "after_vs_idle_pct": round(100 * (r.rss_after - idle) / idle, 1) if idle else None,
            "per_upstream": r.per_upstream, "affinity_mismatch": r.affinity_mismatch,
            "server_cpu_ms_per_change": round(1e3 * r.server_cpu_s / max(r.changes, 1), 1),
            "server_cpu_util": round(r.server_cpu_s / args.duration, 2),
            "client_cpu_util": round(r.client_cpu_s / args.duration, 2),
            # CPU used by everything else on the machine (nginx, other users' jobs): high = noisy run
            "other_cpu_util": round(max(0.0, r.machine_cpu_s - r.server_cpu_s - r.client_cpu_s) / args.duration, 2),
            "worst_5s_window": _worst_window(r.timeline, 5.0),
            "timeline": r.timeline,
        })
    out = {
        "config": {k: v for k, v in vars(args).items() if k != "func"},
        "idle_fresh_mb": round(_mb(idle_fresh), 1), "idle_mb": round(_mb(idle), 1),
        "changes": total_changes, "errors": total_errors,
        "p50_ms": round(pct(50), 1), "p95_ms": round(pct(95), 1), "p99_ms": round(pct(99), 1),
        "mean_ms": round(statistics.fmean(s), 1) if s else None,
        "waves": waves,
        "final_after_vs_idle_pct": waves[-1]["after_vs_idle_pct"] if waves else None,
        "growth_first_to_last_after_mb":
            round(_mb(results[-1].rss_after - results[0].rss_after), 1) if results else None,
        **extra,
    }
    return out


def print_table(summary: dict):
    cfg = summary["config"]
    print()
    print(f"IMC-PID load test: {cfg['sessions']} sessions x {cfg['waves']} wave(s), change every "
          f"{cfg['interval']} s for {cfg['duration']} s, replicas={cfg['replicas']}, url={summary.get('url')}")
    print(f"server RSS idle: fresh {summary['idle_fresh_mb']} MB, after warm-up {summary['idle_mb']} MB; "
          f"machine: {os.cpu_count()} CPUs")
    hdr = ("wave", "open", "open s", "changes", "errors", "p50 ms", "p95 ms", "max ms",
           "RSS open", "RSS peak", "MB/sess", "RSS after", "vs idle", "srv CPU", "ms/chg", "other CPU", "split")
    rows = [hdr]
    for w in summary["waves"]:
        split = " ".join(f"{v}" for _, v in sorted(w["per_upstream"].items()))
        rows.append((w["wave"], w["opened"], w["open_s"], w["changes"], w["errors"], w["p50_ms"], w["p95_ms"],
                     w["max_ms"], w["rss_open_mb"], w["rss_peak_mb"], w["mb_per_session"], w["rss_after_mb"],
                     f"{w['after_vs_idle_pct']:+.1f}%" if w["after_vs_idle_pct"] is not None else "-",
                     f"{w['server_cpu_util']:.0%}", w["server_cpu_ms_per_change"], f"{w['other_cpu_util']:.0%}",
                     split))
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(hdr))]
    for r in rows:
        print("  ".join(str(c).rjust(widths[i]) for i, c in enumerate(r)))
    print(f"all waves: {summary['changes']} changes, {summary['errors']} errors, "
          f"p50 {summary['p50_ms']} ms, p95 {summary['p95_ms']} ms, p99 {summary['p99_ms']} ms")
    for w in summary["waves"]:
        for e in w["error_samples"]:
            print(f"  wave {w['wave']} error: {e}")
    t = summary.get("targets")
    if t:
        print("targets: " + ", ".join(f"{k}: {'OK' if v else 'MISSED'}" for k, v in t.items()))


async def main_async(args) -> dict:
    cluster = None
    if args.url:
        url = args.url
        pids = [int(p) for p in args.server_pids.split(",")] if args.server_pids else []

        def rss_fn():
            return proc_tree_stats(pids)[0]

        def cpu_fn():
            return proc_tree_stats(pids)[1]
        secret = os.environ.get("BOKEH_SECRET_KEY")
    else:
        app = Path(args.app)
        if not app.exists():
            raise SystemExit(f"app {app} not found (use --app or --url)")
        env = {"IMC_CHECK_UNUSED_SESSIONS_MS": str(args.cleanup_ms),
               "IMC_UNUSED_SESSION_LIFETIME_MS": str(args.cleanup_ms),
               "IMC_NUM_PROCS": str(args.procs), "IMC_LOG_LEVEL": "warning"}
        cluster = Cluster(app, replicas=args.replicas, env=env)
        cluster.start()
        url = cluster.url
        rss_fn = cluster.rss
        cpu_fn = cluster.cpu
        secret = cluster.secret_key
    try:
        await asyncio.sleep(1)
        idle_fresh = rss_fn()
        # warm-up: a few sessions to load what the first session loads lazily
        warm = argparse.Namespace(**{**vars(args), "sessions": min(4, args.sessions),
                                     "duration": min(4, args.duration)})
        if args.warmup:
            await run_wave(0, url, warm, rss_fn, secret, cpu_fn)
        idle = rss_fn()
        results = []
        for w in range(1, args.waves + 1):
            r = await run_wave(w, url, args, rss_fn, secret, cpu_fn)
            results.append(r)
            print(f"wave {w}: opened {r.opened}/{r.sessions} in {r.open_s:.1f} s, {r.changes} changes, "
                  f"{len(r.errors)} errors, p50 {r.pct(50):.1f} ms, p95 {r.pct(95):.1f} ms, "
                  f"RSS {_mb(r.rss_before):.0f} -> {_mb(r.rss_open):.0f} (peak {_mb(r.rss_peak):.0f}) "
                  f"-> {_mb(r.rss_after):.0f} MB, server CPU {r.server_cpu_s / args.duration:.0%} "
                  f"({1e3 * r.server_cpu_s / max(r.changes, 1):.0f} ms/change), client CPU "
                  f"{r.client_cpu_s / args.duration:.0%}, other CPU "
                  f"{max(0.0, r.machine_cpu_s - r.server_cpu_s - r.client_cpu_s) / args.duration:.0%}", flush=True)
        summary = summarize(results, idle_fresh, idle, args, {"url": url})
        if rss_fn() == 0:
            summary["note"] = "no server pids: memory not measured"
        summary["targets"] = {
            "p95<=250ms": summary["p95_ms"] <= 250,
            "zero errors": summary["errors"] == 0,
            "<=10MB/session": all(w["mb_per_session"] <= 10 for w in summary["waves"]),
            "after close within 10% of idle": all((w["after_vs_idle_pct"] or 0) <= 10 for w in summary["waves"]),
        }
        return summary
    finally:
        if cluster:
            cluster.stop()


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--sessions", type=int, default=60, help="concurrent sessions per wave")
    ap.add_argument("--duration", type=float, default=60, help="seconds of λ changes per wave")
    ap.add_argument("--interval", type=float, default=2.0, help="seconds between changes of one session")
    ap.add_argument("--waves", type=int, default=3, help="open/run/close cycles (memory must come back)")
    ap.add_argument("--replicas", type=int, default=1, help="panel serve processes (nginx in front if > 1)")
    ap.add_argument("--procs", type=int, default=1, help="IMC_NUM_PROCS of each replica")
    ap.add_argument("--app", default=str(DEFAULT_APP), help="app script to serve (when no --url)")
    ap.add_argument("--url", help="test an already running app at this URL (e.g. http://127.0.0.1:5006/app)")
    ap.add_argument("--server-pids", help="with --url: comma-separated server pids for RSS")
    ap.add_argument("--direct", action="store_true",
                    help="skip the page GET; make signed session ids from BOKEH_SECRET_KEY (like pull_session)")
    ap.add_argument("--full-doc", action="store_true",
                    help="clients build real bokeh Documents (default: thin clients that keep the document "
                         "JSON, so the load generator's CPU does not compete with the server's)")
    ap.add_argument("--timeout", type=float, default=10, help="bound of every single wait")
    ap.add_argument("--open-concurrency", type=int, default=2, help="sessions opened at the same time")
    ap.add_argument("--open-timeout", type=float, default=60, help="bound of opening one session (page load)")
    ap.add_argument("--settle", type=float, default=45, help="max seconds to wait for memory after close")
    ap.add_argument("--settle-min", type=float, default=30,
                    help="min seconds to wait after close (> unused-session cleanup + the trim's quiet time "
                         "+ IMC_MEMORY_TRIM_S + the collection itself, several seconds with 60 sessions)")
    ap.add_argument("--cleanup-ms", type=int, default=1000,
                    help="unused-session check interval and lifetime of the started servers")
    ap.add_argument("--no-warmup", dest="warmup", action="store_false", help="skip the small warm-up wave")
    ap.add_argument("--max-time", type=float, default=None, help="hard limit for the whole run (s)")
    ap.add_argument("--json", help="write the summary as JSON to this file")
    ap.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = ap.parse_args(argv)
    if not (1 <= args.sessions <= 1000 and 1 <= args.replicas <= 8 and 1 <= args.waves <= 20
            and 0 < args.duration <= 3600 and 0.05 <= args.interval <= 60):
        ap.error("out of bounds: sessions 1..1000, replicas 1..8, waves 1..20, duration <= 3600 s")
    if args.url and urlsplit(args.url).hostname not in ("127.0.0.1", "localhost", "::1"):
        ap.error("--url must be a loopback address")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import panel.models  # noqa: F401  (Panel's Bokeh models, to deserialize the documents)
    max_time = args.max_time or (args.waves + 1) * (args.duration + args.settle + 60) + 120
    try:
        summary = asyncio.run(asyncio.wait_for(main_async(args), max_time))
    except asyncio.TimeoutError:
        print(f"load test exceeded --max-time {max_time:.0f} s", file=sys.stderr)
        return 2
    print_table(summary)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2))
        print(f"wrote {args.json}")
    if args.check and not all(summary["targets"].values()):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
