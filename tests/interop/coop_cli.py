"""What the interop scripts share: the repository's golden vectors, a way to run coop, a
free loopback port and a record of failed checks."""

import json
import pathlib
import socket
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
VECTORS = ROOT / "codecs" / "tests" / "vectors"


def run_coop(coop, args, lines):
    """Runs `coop args...` with one input line per item; gives its code, output lines, errors."""
    result = subprocess.run([coop, *args], input="".join(line + "\n" for line in lines),
                            capture_output=True, text=True, check=False)
    return result.returncode, result.stdout.splitlines(), result.stderr


def load_vectors():
    """Every golden vector, with the path of its file."""
    for path in sorted(VECTORS.glob("*.json")):
        for vector in json.loads(path.read_text()):
            yield path, vector


def free_port():
    """A loopback port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# The checks that failed in this process, each printed as it fails.
failures = []


def check(condition, what):
    """Records `what` as a failure unless `condition` holds; gives the condition."""
    if not condition:
        failures.append(what)
        print("FAIL", what, file=sys.stderr)
    return condition
