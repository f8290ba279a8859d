# Sourced by the browser tests: sets `browser` to the installed Chromium, installing
# Debian's `chromium` with apt when it is missing and we are root (about a minute and
# ~290 MB once); otherwise prints "<name>: SKIPPED: …" and exits the test with status 0.
# The caller sets `name` (its prefix in messages).
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
if [ -z "$browser" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "$name: installing chromium with apt"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null \
      || { apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null; }
    browser=$(command -v chromium)
  else
    echo "$name: SKIPPED: no chromium and not root (apt-get install chromium)"
    exit 0
  fi
fi
