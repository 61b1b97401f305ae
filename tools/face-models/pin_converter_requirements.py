#!/usr/bin/env python3
"""Write the pinned requirements of crates/data/src/convert_tflite.py.

Usage: python3 pin_converter_requirements.py > crates/data/src/convert_tflite.requirements.txt

omokage-data installs the converter's packages at fetch time with
`pip install --target DIR --no-deps --only-binary :all: --require-hashes -r FILE`
for the python3 it then runs the converter with.  The file therefore pins every
package the converter imports at run time (found with a clean `pip install --target`
and removing one package at a time) to one version, with the SHA-256 of each wheel
pip may choose for CPython 3.11-3.14 on manylinux x86_64 and aarch64 (pure-Python
wheels have one hash for all).  The hashes come from pip's own resolver
(`pip install --dry-run --report`): nothing is installed.
"""

import json
import os
import subprocess
import sys
import tempfile

PINS = [
    ("tflite", "2.18.0"),
    ("flatbuffers", "26.12.11"),
    ("onnx", "1.23.2"),
    ("numpy", "2.4.6"),
    ("protobuf", "7.37.0"),
    ("ml_dtypes", "0.7.0"),
    ("typing_extensions", "4.16.0"),
]
PYTHONS = ["3.11", "3.12", "3.13", "3.14"]
ARCHES = ["x86_64", "aarch64"]
# Most preferred first, as pip orders them on a current glibc.
GLIBCS = ["2_39", "2_35", "2_34", "2_31", "2_28", "2_27", "2_24", "2_17"]


def report(python, arch):
    """pip's choice of wheel for each pin on CPython `python`, Linux `arch`."""
    abi = "cp" + python.replace(".", "")
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "report.json")
        cmd = [sys.executable, "-m", "pip", "install", "--dry-run", "--quiet",
               "--ignore-installed", "--no-deps", "--only-binary", ":all:",
               "--target", os.path.join(tmp, "t"), "--report", out,
               "--python-version", python, "--implementation", "cp", "--abi", abi]
        for g in GLIBCS:
            cmd += ["--platform", f"manylinux_{g}_{arch}"]
        cmd += ["--platform", f"manylinux2014_{arch}"]
        cmd += [f"{name}=={version}" for name, version in PINS]
        subprocess.run(cmd, check=True)
        with open(out) as f:
            return json.load(f)["install"]


def main():
    hashes = {name: {} for name, _ in PINS}
    for python in PYTHONS:
        for arch in ARCHES:
            for item in report(python, arch):
                name = item["metadata"]["name"].lower().replace("-", "_")
                info = item["download_info"]
                wheel = info["url"].rsplit("/", 1)[1]
                hashes[name][info["archive_info"]["hashes"]["sha256"]] = wheel
    print("# The packages convert_tflite.py imports, pinned with the SHA-256 of each wheel that pip")
    print("# may choose for CPython 3.11-3.14 on manylinux x86_64 / aarch64. Written by")
    print("# tools/face-models/pin_converter_requirements.py; installed with pip --target, --no-deps,")
    print("# --only-binary :all: and --require-hashes (no build code runs).")
    for name, version in PINS:
        found = hashes[name]
        if not found:
            sys.exit(f"no wheel of {name}=={version}")
        print(f"{name}=={version} \\")
        lines = [f"    --hash=sha256:{h}" for h, _ in sorted(found.items(), key=lambda kv: kv[1])]
        print(" \\\n".join(lines))


if __name__ == "__main__":
    main()
