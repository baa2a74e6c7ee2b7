#!/usr/bin/env python3
"""The three.js client check: each MODEL loaded by tests/tools/web_check.html in headless Chromium.

    web_check.py --chromium BIN --modules NODE_MODULES [--vrm] [--seconds S] [--shots DIR] MODEL...

NODE_MODULES holds npm's `three` (and `@pixiv/three-vrm` for --vrm). The files are served from a
loopback HTTP server on a free port; Chromium is driven over the DevTools protocol on a pipe
(--remote-debugging-pipe: no second port, no WebSocket client). Each model gets a fresh tab;
the script waits for the page's title to become "done" or "failed", and collects every console
warning or error, uncaught exception and browser log entry of level warning or error on the way.

Prints one line per model, `WEB {json}`: the page's figures (skinned meshes, bones, vertices
moved, NaN vertices, covered pixels, VRM bones with --vrm), `console` (the warnings and errors)
and `screenshot` (a PNG of the page, in --shots). Exit status 0 when every page finished with
no warning or error, 1 otherwise, 2 when the browser could not be driven at all.
"""

import argparse
import base64
import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))


class Quiet(http.server.SimpleHTTPRequestHandler):
    """Serves the root folder; a request for a missing file is recorded, nothing is printed."""

    missing = []

    def log_message(self, *args):
        pass

    def send_error(self, code, message=None, explain=None):
        if code == 404:
            Quiet.missing.append(self.path)
        super().send_error(code, message, explain)


class Cdp:
    """The DevTools protocol over Chromium's pipe: NUL-separated JSON messages on fds 3 and 4."""

    def __init__(self, proc, to_browser, from_browser):
        self.proc = proc
        self.w = to_browser
        self.r = from_browser
        self.buf = b""
        self.next_id = 0
        self.events = []

    def _read(self, deadline):
        while b"\0" not in self.buf:
            if time.time() > deadline:
                raise TimeoutError("no answer from the browser")
            chunk = os.read(self.r, 1 << 16)
            if not chunk:
                raise RuntimeError("the browser closed its DevTools pipe")
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, params=None, session=None, timeout=30):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        deadline = time.time() + timeout
        while True:
            m = self._read(deadline)
            if m.get("id") == self.next_id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error'].get('message')}")
                return m.get("result", {})
            if "method" in m:
                self.events.append(m)


def complaints(events, session):
    """The warnings and errors among the events of one tab, one line each."""
    out = []
    for e in events:
        if e.get("sessionId") != session:
            continue
        p = e.get("params", {})
        if e["method"] == "Runtime.consoleAPICalled" and p.get("type") in ("warning", "error", "assert"):
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            out.append(f"console.{p['type']}: {text}")
        elif e["method"] == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
        elif e["method"] == "Log.entryAdded":
            entry = p.get("entry", {})
            if entry.get("level") in ("warning", "error"):
                out.append(f"log.{entry['level']} ({entry.get('source')}): {entry.get('text')} {entry.get('url', '')}".strip())
    return out


def check(cdp, base, k, model, args, shots):
    target = cdp.call("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = cdp.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
    for domain in ("Runtime", "Log", "Page"):
        cdp.call(f"{domain}.enable", session=session)
    cdp.call("Emulation.setDeviceMetricsOverride",
             {"width": 640, "height": 480, "deviceScaleFactor": 1, "mobile": False}, session=session)
    name = os.path.basename(model)
    url = f"{base}/web_check.html?model=/models/{k}/{name}&vrm={1 if args.vrm else 0}&seconds={args.seconds}"
    cdp.call("Page.navigate", {"url": url}, session=session)
    deadline = time.time() + args.timeout
    title = "loading"
    while title not in ("done", "failed") and time.time() < deadline:
        time.sleep(0.1)
        title = cdp.call("Runtime.evaluate", {"expression": "document.title", "returnByValue": True},
                         session=session)["result"].get("value")
    res = cdp.call("Runtime.evaluate",
                   {"expression": "JSON.stringify(window.result || null)", "returnByValue": True},
                   session=session)["result"].get("value")
    result = json.loads(res) if res else None
    if title not in ("done", "failed"):
        result = {"error": f"the page did not finish within {args.timeout} s (title '{title}')"}
    out = {"file": name, "title": title}
    out.update(result or {"error": "the page set no result"})
    if shots:
        png = base64.b64decode(cdp.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"])
        path = os.path.join(shots, os.path.splitext(name)[0] + (".vrm-mode" if args.vrm else "") + ".png")
        with open(path, "wb") as f:
            f.write(png)
        out["screenshot"] = path
    out["console"] = complaints(cdp.events, session)
    cdp.call("Target.closeTarget", {"targetId": target})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chromium", required=True)
    ap.add_argument("--modules", required=True, help="a node_modules folder with three (and @pixiv/three-vrm)")
    ap.add_argument("--vrm", action="store_true", help="load with three-vrm's VRMLoaderPlugin")
    ap.add_argument("--seconds", type=float, default=1.0, help="how long to play the clip")
    ap.add_argument("--shots", help="folder for the screenshots")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per page")
    ap.add_argument("models", nargs="+")
    args = ap.parse_args()

    for pkg in ["three"] + (["@pixiv/three-vrm"] if args.vrm else []):
        if not os.path.isdir(os.path.join(args.modules, pkg)):
            print(f"web_check: {args.modules}: no npm package '{pkg}' there", file=sys.stderr)
            return 2
    root = tempfile.mkdtemp(prefix="autorig-web-")
    profile = tempfile.mkdtemp(prefix="autorig-chromium-")
    proc = None
    try:
        os.symlink(os.path.abspath(args.modules), os.path.join(root, "node_modules"))
        shutil.copy(os.path.join(HERE, "web_check.html"), root)
        os.mkdir(os.path.join(root, "models"))
        # Each model's folder, so a .gltf's sidecar files are served beside it.
        for k, m in enumerate(args.models):
            os.symlink(os.path.dirname(os.path.abspath(m)), os.path.join(root, "models", str(k)))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=root))
        threading.Thread(target=server.serve_forever, daemon=True).start()
        base = f"http://127.0.0.1:{server.server_address[1]}"

        # fds 3 (commands in) and 4 (answers out) in the child, as --remote-debugging-pipe wants:
        # dup2'd after the fork; close_fds=False keeps them (Python's own fds are not inheritable).
        to_r, to_w = os.pipe()
        from_r, from_w = os.pipe()

        def pipes():
            os.dup2(to_r, 3)
            os.dup2(from_w, 4)

        flags = ["--headless=new", "--remote-debugging-pipe", f"--user-data-dir={profile}",
                 "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=640,480",
                 "--mute-audio", "about:blank"]
        if os.geteuid() == 0:
            flags.insert(0, "--no-sandbox")
        proc = subprocess.Popen([args.chromium] + flags, preexec_fn=pipes, close_fds=False,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        os.close(to_r)
        os.close(from_w)
        cdp = Cdp(proc, to_w, from_r)
        cdp.call("Target.setDiscoverTargets", {"discover": False})
        if args.shots:
            os.makedirs(args.shots, exist_ok=True)
        ok = True
        for k, m in enumerate(args.models):
            Quiet.missing.clear()
            out = check(cdp, base, k, m, args, args.shots)
            out["console"] += [f"http 404: {p}" for p in Quiet.missing]
            print("WEB " + json.dumps(out, sort_keys=True), flush=True)
            ok = ok and out["title"] == "done" and not out["console"] and "error" not in out
        try:
            cdp.call("Browser.close", timeout=5)
        except Exception:
            pass
        return 0 if ok else 1
    except Exception as e:
        print(f"web_check: could not drive {args.chromium}: {e}", file=sys.stderr)
        return 2
    finally:
        if proc is not None:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        shutil.rmtree(root, ignore_errors=True)
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
