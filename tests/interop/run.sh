#!/usr/bin/env bash
# Interop tests against implementations written by others — asn1tools for UPER, the Python
# eclipse-zenoh peer for the wire, ETSI's CAM modules for the size of a real CAM, rosbags for
# ROS 2's CDR of ros2/coop_msgs — from a virtual environment this script creates itself from
# pinned versions (tests/interop/requirements*.txt).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv="$here/.venv"

pins=$(cat "$here/requirements.txt" "$here/requirements-no-deps.txt")
if [ ! -x "$venv/bin/python" ] || [ "$pins" != "$(cat "$venv/pins" 2>/dev/null)" ]; then
    echo "creating $venv"
    rm -rf "$venv"
    python3 -m venv "$venv"
    pip=("$venv/bin/pip" install --quiet --disable-pip-version-check)
    "${pip[@]}" -r "$here/requirements.txt"
    "${pip[@]}" --no-deps -r "$here/requirements-no-deps.txt"
    printf '%s' "$pins" > "$venv/pins"
fi

# COOP_BIN: a coop binary already built (.ci/run gives the one its `cargo test` built, which
# a plain `cargo build --bin coop` would build again, Zenoh and all, with other features).
if [ -n "${COOP_BIN:-}" ]; then
    coop=$COOP_BIN
else
    cargo build --quiet --bin coop --manifest-path "$root/Cargo.toml"
    coop="${CARGO_TARGET_DIR:-$root/target}/debug/coop"
fi
"$venv/bin/python" "$here/asn1_interop.py" check --coop "$coop"
"$venv/bin/python" "$here/zenoh_interop.py" --coop "$coop"
"$venv/bin/python" "$here/etsi_cam.py" check
"$venv/bin/python" "$here/ros2_cdr.py" check --coop "$coop"
"$venv/bin/python" "$here/ros2_zenoh.py" --coop "$coop"
