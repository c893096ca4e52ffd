"""The parsed ASN.1 modules kept on disk as plain JSON, so a start skips the ASN.1 parser.

Parsing our modules (``asn1tools.parse_files``, pyparsing) costs about 0.3 s, most of a
``v2v bsm decode`` call; compiling the parsed dict (``asn1tools.compile_dict``) and the
hardening take a few hundredths. So only the parser's result is cached: pure data (dicts,
lists, tuples, strings, integers), never pickles or anything else that could run, and
:mod:`j2735.spec` compiles and hardens it on every start exactly as before.

The file is keyed by everything its content depends on (the module files' names and bytes,
the asn1tools and pyparsing versions, and the source of the code given as
``depends_on``), and it carries a SHA-256 of its body. A file that is corrupt, stale, not
the user's own or writable by others, or a folder like that, is never read: the modules
are parsed again and the cache rewritten, or, when it cannot be written, just skipped.
Writes are atomic (a temporary file, then ``os.replace``), so a reader never sees half a
file. Where: ``$V2V_CACHE/j2735``, else ``$XDG_CACHE_HOME/v2vsim/j2735``, else
``~/.cache/v2vsim/j2735``; any of it is safe to delete.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import stat
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["CACHE_ENV", "cache_folder", "cache_key", "dumps", "loads", "modules_json"]

log = logging.getLogger(__name__)

#: Environment variable naming v2vsim's cache folder (the codec's file goes in ``j2735/``).
CACHE_ENV = "V2V_CACHE"
#: Version of the file layout below; part of the key.
FORMAT = 1
_TUPLE = "__tuple__"
"""The key of the one-member JSON object that stands for a tuple (JSON has none)."""


def cache_folder() -> Path:
    """The folder of the codec's cache file (it may not exist yet)."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        # The XDG spec: a relative XDG_CACHE_HOME is invalid and is to be ignored.
        base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
        root = base / "v2vsim"
    return Path(root) / "j2735"


def cache_key(sources: Sequence[Path], depends_on: Sequence[Path],
              versions: Sequence[str]) -> str:
    """SHA-256 (hex) of what the parsed modules depend on: the format, `versions`, each
    source's name and bytes (in order), and each `depends_on` file's bytes.

    Raises:
        OSError: a file cannot be read.
    """
    digest = hashlib.sha256(f"v2vsim j2735 modules format {FORMAT}\n".encode())
    for version in versions:
        digest.update(f"version {version}\n".encode())
    for kind, paths in (("source", sources), ("code", depends_on)):
        for path in paths:
            data = Path(path).read_bytes()
            digest.update(f"{kind} {Path(path).name} {len(data)}\n".encode())
            digest.update(data)
    return digest.hexdigest()


def _tagged(value: Any) -> Any:
    """`value` with every tuple as ``{"__tuple__": [...]}``."""
    if isinstance(value, dict):
        return {key: _tagged(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        items = [_tagged(item) for item in value]
        return {_TUPLE: items} if isinstance(value, tuple) else items
    return value


def _untag(obj: dict) -> Any:
    return tuple(obj[_TUPLE]) if len(obj) == 1 and _TUPLE in obj else obj


def dumps(parsed: dict) -> str:
    """The parsed modules as JSON text that :func:`loads` turns back into an equal dict.

    Raises:
        ValueError: `parsed` holds something JSON cannot carry exactly (a key that is
            not a string, a dict that looks like a tagged tuple, a set or another type).
    """
    try:
        text = json.dumps(_tagged(parsed), separators=(",", ":"), allow_nan=False)
    except TypeError as exc:
        raise ValueError(f"the parsed modules are not JSON data: {exc}") from None
    if loads(text) != parsed:  # `==` tells a tuple from a list; JSON keeps True apart from 1
        raise ValueError("the parsed modules do not survive a JSON round trip")
    return text


def loads(text: str) -> dict:
    """The parsed modules from :func:`dumps` text (a fresh dict: compiling changes it)."""
    return json.loads(text, object_hook=_untag)


def _refusal(st: os.stat_result, what: str) -> str | None:
    """Why a cache file or folder with status `st` must not be trusted (None: it may)."""
    getuid = getattr(os, "getuid", None)
    if getuid is not None and st.st_uid != getuid():
        return f"{what} is owned by uid {st.st_uid}, not by this user"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"{what} is writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _trusted_folder(folder: Path) -> bool:
    try:
        st = os.stat(folder)
    except OSError:
        return False
    why = "not a folder" if not stat.S_ISDIR(st.st_mode) else _refusal(st, "the folder")
    if why:
        log.debug("j2735 spec cache %s not used: %s", folder, why)
    return why is None


def _read(path: Path, key: str) -> str | None:
    """The body of the cache file at `path` if it is trustworthy and holds `key`."""
    if not _trusted_folder(path.parent):
        return None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None  # absent (a cold cache), or a symbolic link
    with os.fdopen(fd, "rb") as stream:
        st = os.fstat(stream.fileno())
        why = "not a regular file" if not stat.S_ISREG(st.st_mode) else _refusal(st, "it")
        if why:
            log.debug("j2735 spec cache %s not used: %s", path, why)
            return None
        data = stream.read()
    header, _, body = data.partition(b"\n")
    try:
        meta = json.loads(header)
        if (type(meta) is dict and meta.get("format") == FORMAT and meta.get("key") == key
                and meta.get("sha256") == hashlib.sha256(body).hexdigest()):
            return body.decode("utf-8")
    except ValueError:  # not JSON, not UTF-8
        pass
    log.debug("j2735 spec cache %s not used: stale or damaged", path)
    return None


def _make_folder(folder: Path) -> None:
    """Make `folder` and v2vsim's cache folder above it, each 0700, if missing."""
    os.makedirs(folder.parent.parent, exist_ok=True)
    for path in (folder.parent, folder):
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass


def _write(path: Path, key: str, body: str) -> None:
    """Write the cache file atomically; skip it (a debug log) where that is not possible."""
    try:
        _make_folder(path.parent)
        if not _trusted_folder(path.parent):
            return
        data = body.encode("utf-8")
        header = json.dumps({"format": FORMAT, "key": key,
                             "sha256": hashlib.sha256(data).hexdigest()}).encode()
        fd, temp = tempfile.mkstemp(prefix=".modules-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as stream:
                stream.write(header + b"\n" + data)
            os.replace(temp, path)
        except BaseException:
            os.unlink(temp)
            raise
    except OSError as exc:
        log.debug("j2735 spec cache %s not written: %s", path, exc)


def modules_json(sources: Sequence[Path], depends_on: Sequence[Path], versions: Sequence[str],
                 parse: Callable[[list[str]], dict]) -> str:
    """The :func:`dumps` text of ``parse([sources])``, from the cache when it holds it.

    On a miss the sources are parsed, and the result is written to the cache when the
    cache folder can be trusted and written; the text returned is the same either way.
    """
    try:
        key = cache_key(sources, depends_on, versions)
    except OSError as exc:  # a key input cannot be read: no cache at all
        log.debug("j2735 spec cache not used: %s", exc)
        return dumps(parse([str(p) for p in sources]))
    path = cache_folder() / f"modules-{key[:32]}.json"
    body = _read(path, key)
    if body is None:
        body = dumps(parse([str(p) for p in sources]))
        _write(path, key, body)
    return body
