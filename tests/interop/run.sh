#!/usr/bin/env bash
# Interop tests against implementations written by others — asn1tools for UPER, the Python
# eclipse-zenoh peer for the wire — from a virtual environment this script creates itself
# from pinned versions (tests/interop/requirements.txt).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv="$here/.venv"

if [ ! -x "$venv/bin/python" ] || ! cmp -s "$here/requirements.txt" "$venv/requirements.txt"; then
    echo "creating $venv"
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
    cp "$here/requirements.txt" "$venv/requirements.txt"
fi

cargo build --quiet --bin coop --manifest-path "$root/Cargo.toml"
coop="${CARGO_TARGET_DIR:-$root/target}/debug/coop"
"$venv/bin/python" "$here/asn1_interop.py" check --coop "$coop"
"$venv/bin/python" "$here/zenoh_interop.py" --coop "$coop"
