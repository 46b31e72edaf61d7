#!/usr/bin/env bash
# Runs every test: sets up the Python venv with the pinned third-party peers the tests run
# against (zenoh-cli, eclipse-zenoh, rerun-sdk), then `cargo test` on the whole workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${BIOMIM_VENV:-$HOME/.cache/biomim/venv}"
REQ=tests/python/requirements.txt
if ! [ -x "$VENV/bin/python" ] || ! cmp -s "$REQ" "$VENV/.biomim-requirements"; then
  echo "setting up $VENV from $REQ" >&2
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$REQ"
  cp "$REQ" "$VENV/.biomim-requirements"
fi
export BIOMIM_VENV="$VENV"
# The house style (rustfmt.toml): checked first, as it takes a second; skipped, said, where the
# toolchain has no rustfmt.
if cargo fmt --version >/dev/null 2>&1; then
  cargo fmt --all -- --check || { echo "cargo fmt --all -- --check: the code above is not in the house style (run cargo fmt --all)" >&2; exit 1; }
else
  echo "rustfmt not installed: the style check is skipped" >&2
fi
# Build once, with the optimised profile the experiments need; tests run the real binary.
exec cargo test --release --workspace "$@"
