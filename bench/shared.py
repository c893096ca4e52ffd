"""Where the benchmarks find the real data: ``$V2V_SHARED``, else ``shared`` beside the repo
(the same rule as the tests' ``tests/conftest.py``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if sys.path[0] != str(ROOT):  # run as a script: the packages come before bench/ (whose
    sys.path.insert(0, str(ROOT))  # predictor.py would shadow the predictor package)


def shared_dir() -> Path:
    """The shared data folder (it may not exist)."""
    env = os.environ.get("V2V_SHARED")
    return Path(env) if env else ROOT.parent / "shared"


def conformance_file(name: str) -> Path:
    """``shared/conformance/NAME``; exits with status 2 and one error line when absent."""
    path = shared_dir() / "conformance" / name
    if not path.is_file():
        print(f"error: {path} not found (set V2V_SHARED)", file=sys.stderr)
        raise SystemExit(2)
    return path


def bare_specification():
    """Our ASN.1 modules compiled by plain asn1tools (UPER), without v2vsim's hardening."""
    import asn1tools

    from asn import module_paths
    return asn1tools.compile_files([str(p) for p in module_paths()], "uper")


def bare_decode(spec, data: bytes):
    """A BSM frame decoded by bare asn1tools: ``MessageFrame`` -> ``BasicSafetyMessage``
    -> each Part II element, the steps any asn1tools user must take for open types."""
    from j2735.message_ids import PART_II_TYPES

    frame = spec.decode("MessageFrame", data)
    bsm = spec.decode("BasicSafetyMessage", frame["value"])
    for part in bsm.get("partII", ()):
        part["partII-Value"] = spec.decode(PART_II_TYPES[part["partII-Id"]], part["partII-Value"])
    return bsm
