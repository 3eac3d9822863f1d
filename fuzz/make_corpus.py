#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpus (fuzz/corpus/<target>/) from the golden vectors
(codecs/tests/vectors/*.json) and a few hand-made malformed cases. Run from anywhere; the
files it writes are committed, so that every fuzz run starts from the same seeds."""

import hashlib
import json
import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent
VECTORS = ROOT.parent / "codecs" / "tests" / "vectors"
CORPUS = ROOT / "corpus"


def write(target, name, data):
    folder = CORPUS / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


def envelope(codec, payload, signer=7, session=1_000, generated_at=1_500, sequence=3):
    """A signed envelope's layout (docs/security.md) with a zero signature: it parses, and
    the verifier takes it as far as the signature check."""
    header = b"C5" + bytes([1, codec]) + struct.pack(">IQQI", signer, session, generated_at, sequence)
    return header + payload + bytes(64)


def main():
    for path in sorted(VECTORS.glob("*.json")):
        for entry in json.loads(path.read_text()):
            name = f"{path.stem}-{entry['name']}"
            uper = bytes.fromhex(entry["uper"])
            bincode = bytes.fromhex(entry["bincode"])
            text = json.dumps(entry["message"], separators=(",", ":")).encode()
            for target, data in [("uper", uper), ("bincode", bincode), ("json", text)]:
                write(target, name, data)
                # Malformed: cut in half, and one byte too many.
                write(target, f"{name}-half", data[: len(data) // 2])
                write(target, f"{name}-trailing", data + b"\x00")
            for code, data in [(1, uper), (2, bincode), (3, text)]:
                write("envelope", f"{name}-codec{code}", envelope(code, data))
    # Hostile bincode: a huge length prefix (varint tag 253, then u64::MAX) and a bad tag.
    write("bincode", "hostile-length", bytes([1, 1, 253]) + b"\xff" * 8)
    write("bincode", "hostile-tag", bytes([1, 200]) + bytes(16))
    write("uper", "all-ones", b"\xff" * 64)
    write("json", "deep", b"[" * 512)
    write("json", "not-a-message", b'{"type":"cam","station_id":-1}')
    write("envelope", "no-magic", b"XX" + bytes(90))
    write("envelope", "version-9", b"C5\x09\x01" + bytes(88))
    write("envelope", "codec-0", envelope(0, b""))
    write("envelope", "short", b"C5\x01")
    count = sum(1 for _ in CORPUS.rglob("*") if _.is_file())
    digest = hashlib.sha256()
    for file in sorted(CORPUS.rglob("*")):
        if file.is_file():
            digest.update(file.read_bytes())
    print(f"{count} seed files, sha256 {digest.hexdigest()[:16]}")


if __name__ == "__main__":
    main()
