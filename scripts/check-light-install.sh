#!/usr/bin/env sh
# The light install: `pip install .` alone (no extras) into a fresh virtual environment must
# refine a bundled sequence with a shipped policy, evaluate it, serve it in the browser viewer
# and refine it over the network, without PyTorch, and a command that needs an extra must
# name it. Prints the install's time and size.
set -eu
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
started=$(date +%s)
"$PYTHON" -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install --quiet --upgrade pip
"$WORK/venv/bin/python" -m pip install --quiet .
installed=$(date +%s)
echo "light install: $((installed - started)) s, $(du -sm "$WORK/venv" | cut -f1) MB"
BIN="$WORK/venv/bin"
if "$BIN/python" -c "import torch" 2>/dev/null; then
  echo "error: the light install pulled in PyTorch" >&2
  exit 1
fi
INPUT="$("$BIN/python" -c "from hoic.data.bundled import bundled_sequences; print(bundled_sequences('box')[0])")"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
run() {  # a command's output only when it fails (its progress bars are long)
  "$@" > "$WORK/out.txt" 2>&1 || { cat "$WORK/out.txt" >&2; exit 1; }
}
run "$BIN/hoic" refine --policy box --input "$INPUT" --out "$WORK/refined.npz"
run "$BIN/hoic" evaluate --input "$INPUT" --refined "$WORK/refined.npz" --out "$WORK/report"
grep -q "| metric | input | hoic |" "$WORK/out.txt"
test -s "$WORK/report/compare.mp4"
# the core install views: the browser viewer serves its page
run "$BIN/python" -c "
import urllib.request
from hoic.data import load_sequence
from hoic.render.view import Viewer
with Viewer(port=0) as viewer:
    viewer.add_sequence('box', load_sequence('$INPUT'))
    assert b'<html' in urllib.request.urlopen(viewer.url, timeout=30).read()
"
# and streams: a server refines a replayed clip as hoic refine does
run "$BIN/python" -c "
import numpy as np
from hoic.data import load_sequence
from hoic.policy import Policy
from hoic.policy.bundled_policies import bundled_policy_path
from hoic.refine import refine_sequence
from hoic.stream import ServeConfig, StreamServer, replay
clip = load_sequence('$INPUT').slice_frames(0, 80)
policy = Policy.load(bundled_policy_path('box'))
with StreamServer([policy], ServeConfig(port=0, workers=1)).start() as server:
    streamed = replay(clip, server.url).refined.sequence
assert np.array_equal(streamed.obj_pos, refine_sequence(policy, clip).sequence.obj_pos)
"
if "$BIN/hoic" train --object box --data "$WORK" --out "$WORK/run" 2> "$WORK/train.txt"; then
  echo "error: hoic train ran without the train extra" >&2
  exit 1
fi
grep -q "pip install 'hoic\[train\]'" "$WORK/train.txt" || { cat "$WORK/train.txt" >&2; exit 1; }
echo "light install: refine, evaluate, view and stream ran without PyTorch; hoic train names its extra"
