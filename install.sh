#!/usr/bin/env bash
# One-step set-up on a fresh machine: a virtual environment in .venv with webagent (training, tests and the
# Selenium baseline and the Ray backend included) and a Chromium for Playwright to drive. Safe to re-run.
set -euo pipefail
cd "$(dirname "$0")"

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
PY=.venv/bin/python
"$PY" -m pip install -q --upgrade pip >/dev/null
# torch is pinned to the CPU build that installs offline here; a plain "torch" would pull a multi-GB CUDA build.
"$PY" -m pip install -q "torch==2.13.0"
"$PY" -m pip install -q -e ".[train,test,baseline,distributed]"

# A browser: keep one that webagent already finds; else Debian's chromium when we are root with apt,
# else Playwright's own download.
if ! "$PY" -m webagent.browser >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    echo "install.sh: installing Debian's chromium and chromium-driver" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) >/dev/null
  else
    echo "install.sh: installing Playwright's chromium" >&2
    "$PY" -m playwright install chromium
  fi
fi
"$PY" -m webagent.browser

# WordNet, for matching goal words to their synonyms (click-checkboxes-soft's "similar to big" -> "huge"); without
# it webagent still works and trains policies without that goal-match channel.
if ! "$PY" -c "import sys; from webagent.policies.wordnet import find_wordnet; sys.exit(find_wordnet() is None)"; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    echo "install.sh: installing Debian's wordnet-base" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq wordnet-base) >/dev/null \
      || echo "install.sh: no wordnet-base; policies train without synonym matching" >&2
  else
    echo "install.sh: no WordNet found (apt install wordnet-base, or python -m nltk.downloader wordnet);" \
         "policies train without synonym matching" >&2
  fi
fi

# The files of sites we do not ship (examples/todomvc: the TodoMVC apps, from npm) go to the cache, once
# (~/.cache/webagent/sites; WEBAGENT_CACHE moves it). Without npm, or offline, their tests and benchmarks skip.
if command -v npm >/dev/null; then
  .venv/bin/webagent sites fetch examples/todomvc/todomvc.json \
    || echo "install.sh: could not fetch the TodoMVC apps; their tests skip (retry: webagent sites fetch examples/todomvc/todomvc.json)" >&2
else
  echo "install.sh: npm not found, so the TodoMVC apps (examples/todomvc) are not fetched and their tests skip;" \
       "install npm, then run: .venv/bin/webagent sites fetch examples/todomvc/todomvc.json" >&2
fi
