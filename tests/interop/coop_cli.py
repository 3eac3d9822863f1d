"""What the interop scripts share: the repository's golden vectors and a way to run coop."""

import json
import pathlib
import subprocess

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
