#!/usr/bin/env python3
"""Drive a replay page of `exocal view` in headless Chromium over the DevTools protocol.

Standard library only: Chromium speaks the protocol over two pipes
(--remote-debugging-pipe: it reads commands from fd 3 and writes replies to fd 4, each
message a JSON text ending in NUL). Checks, on PAGE (a path):

- the page loads with no console error, no uncaught exception and no network request
  (every request other than the page's own file:// URL and data:/blob: URLs fails);
- a WebGL context exists;
- the deep link #t=T opens the page paused at the frame nearest T, #t=T&play plays;
- pressing play advances the frame readout;
- the slider moves the hand: screenshots of the 3-D view at two times differ inside the
  box where the hand is at either time and match outside it;
- toggling a method off removes its pixels (its flat colour) from the view;
- the frames drawn per second while playing (Chromium's own frame timing: the
  requestAnimationFrame timestamps), beside its peer in the same run, the frame rate of the
  paused page (what the machine's load leaves to any page), and the page's own work per
  frame (median and 95th percentile, ms), written with the other measures to
  OUT/measures.json.

Screenshots go to OUT (default target/view-browser/). Exit status 1 on a failed check.
"""
import base64
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
import zlib


class Browser:
    def __init__(self, chromium, width, height):
        self.profile = tempfile.mkdtemp(prefix="exocal-view-chromium-")
        to_child_r, self.to_child_w = os.pipe()
        self.from_child_r, from_child_w = os.pipe()
        # Chromium expects the pipes at fd 3 (its input) and fd 4 (its output).
        def child_fds():
            # Through fresh descriptors, so that neither pipe end is overwritten before
            # it is moved, and both lose close-on-exec.
            r, w = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(r, 3)
            os.dup2(w, 4)
        flags = [
            "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--disable-extensions", "--disable-default-apps", "--hide-scrollbars",
            "--remote-debugging-pipe", f"--user-data-dir={self.profile}", f"--window-size={width},{height}",
            "about:blank",
        ]
        self.proc = subprocess.Popen([chromium, *flags], close_fds=False, preexec_fn=child_fds,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self.buf = b""
        self.next_id = 0
        self.events = []
        self.session = None

    def _read_message(self):
        while b"\0" not in self.buf:
            chunk = os.read(self.from_child_r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the DevTools pipe")
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def send(self, method, params=None, session=True):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        os.write(self.to_child_w, json.dumps(msg).encode() + b"\0")
        while True:
            m = self._read_message()
            if m.get("id") == self.next_id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            if "method" in m:
                self.events.append(m)

    def pump(self):
        """Collect the events that arrived so far (a round trip flushes them)."""
        self.send("Runtime.evaluate", {"expression": "0"})

    def evaluate(self, expression, await_promise=False):
        r = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                           "awaitPromise": await_promise})
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression[:60]}…: {r['exceptionDetails'].get('exception', {}).get('description')}")
        return r["result"].get("value")

    def wait_for(self, expression, what, seconds=60.0):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if self.evaluate(expression):
                return
            time.sleep(0.05)
        errors = [e for e in self.events if e["method"] in ("Runtime.exceptionThrown", "Runtime.consoleAPICalled")]
        raise RuntimeError(f"gave up waiting for {what} after {seconds:.0f} s; page events: {json.dumps(errors)[:2000]}")

    def close(self):
        try:
            self.send("Browser.close", session=False)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        subprocess.run(["rm", "-rf", self.profile])


def decode_png(data):
    """RGBA or RGB 8-bit non-interlaced PNG (what Chromium writes) → (w, h, channels, rows of bytes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (length,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and ctype in (2, 6) and interlace == 0, f"unsupported PNG {depth} {ctype} {interlace}"
            ch = 4 if ctype == 6 else 3
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = w * ch
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            left = line[i - ch] if i >= ch else 0
            up, ul = prev[i], (prev[i - ch] if i >= ch else 0)
            if f == 1:
                line[i] = (line[i] + left) & 255
            elif f == 2:
                line[i] = (line[i] + up) & 255
            elif f == 3:
                line[i] = (line[i] + ((left + up) >> 1)) & 255
            elif f == 4:
                p = left + up - ul
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - ul)
                line[i] = (line[i] + (left if pa <= pb and pa <= pc else up if pb <= pc else ul)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, ch, rows


def main():
    page = os.path.abspath(sys.argv[1])
    out = os.path.abspath(sys.argv[2] if len(sys.argv) > 2 else "target/view-browser")
    chromium = os.environ.get("CHROMIUM", "chromium")
    os.makedirs(out, exist_ok=True)
    url = "file://" + page
    width, height = 1280, 800
    problems, measures = [], {"page": os.path.basename(page), "page_bytes": os.path.getsize(page)}
    started = time.monotonic()
    b = Browser(chromium, width, height)
    try:
        target = next(t for t in b.send("Target.getTargets", session=False)["targetInfos"] if t["type"] == "page")
        b.session = b.send("Target.attachToTarget", {"targetId": target["targetId"], "flatten": True},
                           session=False)["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            b.send(domain + ".enable")
        b.send("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1,
                                                     "mobile": False})

        def load(fragment):
            b.send("Page.navigate", {"url": url + fragment})
            b.wait_for("window.exocalView !== undefined && window.exocalView.ready === true", "the page to be ready")

        def screenshot(name):
            rect = b.evaluate("(() => { const r = document.getElementById('scene').getBoundingClientRect();"
                              " return [r.x, r.y, r.width, r.height]; })()")
            png = base64.b64decode(b.send("Page.captureScreenshot", {"format": "png", "clip": {
                "x": rect[0], "y": rect[1], "width": rect[2], "height": rect[3], "scale": 1}})["data"])
            with open(os.path.join(out, name + ".png"), "wb") as f:
                f.write(png)
            return decode_png(png)

        # Deep link, paused.
        load("#t=2.21")
        first = b.evaluate("(() => { const v = exocalView; return {frame: v.frame, playing: v.playing,"
                           " t: v.data.time_s[v.frame], want: v.frameAt(2.21), n: v.data.time_s.length}; })()")
        measures["frames"] = first["n"]
        if first["frame"] != first["want"] or first["playing"]:
            problems.append(f"#t=2.21 opened at frame {first['frame']} (playing {first['playing']}), "
                            f"expected frame {first['want']} paused")
        webgl = b.evaluate("(() => { const gl = exocalView.renderer.getContext();"
                           " return (gl instanceof WebGL2RenderingContext) ? 'webgl2' :"
                           " (gl instanceof WebGLRenderingContext) ? 'webgl' : null; })()")
        measures["webgl"] = webgl
        if not webgl:
            problems.append("no WebGL context")

        # The slider moves the hand: two times, the hand's box at either, compared pixels.
        f0, f1 = b.evaluate("(() => { const n = exocalView.data.time_s.length; return [0, Math.floor(n / 4)]; })()")
        for f in (f0, f1):
            b.evaluate(f"(() => {{ const s = document.getElementById('time'); s.value = '{f}';"
                       " s.dispatchEvent(new Event('input')); })()")
            if b.evaluate("exocalView.frame") != f:
                problems.append(f"the slider set to {f} left the view at frame {b.evaluate('exocalView.frame')}")
        box = b.evaluate(f"exocalView.screenBox([{f0}, {f1}])")
        b.evaluate(f"exocalView.setFrame({f0})")
        w, h, ch, img0 = screenshot("view-slider-a")
        b.evaluate(f"exocalView.setFrame({f1})")
        _, _, _, img1 = screenshot("view-slider-b")
        pad = 12
        x0, y0, x1, y1 = box["x0"] - pad, box["y0"] - pad, box["x1"] + pad, box["y1"] + pad
        inside = outside = 0
        for y in range(h):
            r0, r1 = img0[y], img1[y]
            if r0 == r1:
                continue
            for x in range(w):
                if r0[x * ch:x * ch + 3] != r1[x * ch:x * ch + 3]:
                    if x0 <= x <= x1 and y0 <= y <= y1:
                        inside += 1
                    else:
                        outside += 1
        measures["slider_changed_px"] = {"inside_hand_box": inside, "outside": outside}
        if inside < 200:
            problems.append(f"moving the slider changed only {inside} pixels where the hand is")
        if outside > 0:
            problems.append(f"moving the slider changed {outside} pixels outside the hand's box")

        # Toggling a method removes its pixels.
        key, color = b.evaluate("(() => { const m = exocalView.data.methods[0]; return [m.key, m.color]; })()")
        rgb = tuple(int(color[i:i + 2], 16) for i in (1, 3, 5))

        def count(rows):
            c = 0
            for row in rows:
                for x in range(0, len(row), ch):
                    if all(abs(row[x + k] - rgb[k]) <= 2 for k in range(3)):
                        c += 1
            return c
        before = count(screenshot("view-toggle-on")[3])
        b.evaluate(f"document.getElementById('show-{key}').click()")
        after = count(screenshot("view-toggle-off")[3])
        b.evaluate(f"document.getElementById('show-{key}').click()")
        measures["toggle_px"] = {"method": key, "color": color, "on": before, "off": after}
        if before < 100 or after > 0:
            problems.append(f"toggling {key} off: {before} pixels of {color} before, {after} after")

        # Play advances the frame readout; frames drawn per second while playing.
        b.evaluate("exocalView.setFrame(0)")
        clock0 = b.evaluate("document.getElementById('clock').textContent")
        b.evaluate("document.getElementById('play').click()")
        fps = b.evaluate("""new Promise((done) => {
            const stamps = [];
            const step = (t) => { stamps.push(t); if (stamps.length < 121 && exocalView.playing) requestAnimationFrame(step);
              else done({frames: stamps.length - 1, seconds: (stamps[stamps.length - 1] - stamps[0]) / 1000}); };
            requestAnimationFrame(step); })""", await_promise=True)
        clock1 = b.evaluate("document.getElementById('clock').textContent")
        b.evaluate("exocalView.pause()")
        work = b.evaluate("exocalView.workMs.slice().sort((a, b) => a - b)")
        # The peer in the same run: the browser's own frame rate with nothing to draw (the
        # page paused), the ceiling that the machine's load leaves to any page.
        idle = b.evaluate("""new Promise((done) => {
            const stamps = [];
            const step = (t) => { stamps.push(t); if (stamps.length < 121) requestAnimationFrame(step);
              else done({frames: stamps.length - 1, seconds: (stamps[stamps.length - 1] - stamps[0]) / 1000}); };
            requestAnimationFrame(step); })""", await_promise=True)
        rate = lambda r: r["frames"] / r["seconds"] if r["seconds"] > 0 else None
        measures["play"] = {"readout_before": clock0, "readout_after": clock1, **fps, "fps": rate(fps),
                            "idle_fps": rate(idle),
                            "work_ms_median": work[len(work) // 2] if work else None,
                            "work_ms_p95": work[int(0.95 * (len(work) - 1))] if work else None}
        if clock0 == clock1:
            problems.append(f"play did not advance the frame readout ({clock0!r})")
        screenshot("view-playing")

        # #t=…&play plays from that time.
        load("#t=1.0&play")
        b.wait_for("exocalView.playing && exocalView.frame > exocalView.frameAt(1.0)", "the deep link to play")
        b.evaluate("exocalView.pause()")

        b.pump()
        for e in b.events:
            m, p = e["method"], e.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                problems.append("console error: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
            elif m == "Runtime.exceptionThrown":
                problems.append("uncaught exception: " + p["exceptionDetails"].get("exception", {}).get("description", ""))
            elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
                problems.append("browser error: " + p["entry"]["text"])
            elif m == "Network.requestWillBeSent":
                u = p["request"]["url"]
                if not (u.startswith(url) or u.startswith("data:") or u.startswith("blob:") or u == "about:blank"):
                    problems.append("network request: " + u)
    finally:
        b.close()
    measures["seconds"] = round(time.monotonic() - started, 1)
    with open(os.path.join(out, "measures.json"), "w") as f:
        json.dump(measures, f, indent=1)
    print("view-browser-test:", json.dumps(measures))
    for p in problems:
        print("view-browser-test:", p)
    print(f"view-browser-test: {'FAILED' if problems else 'ok'}: {measures['page']}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
