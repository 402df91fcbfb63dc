"""Checkpoints of a Monte Carlo run: one file per finished chunk, written atomically.

Layout of a run directory DIR:

    DIR/run.json                       settings of the run and their SHA-256 hash
    DIR/chunks/s{S:03d}_c{C:06d}.npz   per-realisation results of chunk C at speed index S

A chunk file is written to a temporary name in the same directory, flushed to disk and renamed
(`os.replace`, atomic on POSIX), so a run killed at any instant leaves only whole chunk files.
Every chunk file carries the settings hash; a run started on a DIR whose `run.json` has a
different hash is refused (`SettingsMismatch`), so results of different settings never mix.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import jax
import numpy as np

RUN_FILE = "run.json"
CHUNK_DIR = "chunks"


class SettingsMismatch(ValueError):
    """The run directory holds results of different settings."""


def fingerprint(obj: Any) -> str:
    """SHA-256 of a PyTree: its structure (including static fields, e.g. a track's grid) and
    the bytes, dtype and shape of every leaf. Typed PRNG keys are hashed by their key data."""
    h = hashlib.sha256()
    leaves, treedef = jax.tree_util.tree_flatten(obj)
    h.update(str(treedef).encode())
    for leaf in leaves:
        if isinstance(leaf, jax.Array) and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            h.update(str(jax.random.key_impl(leaf)).encode())
            leaf = jax.random.key_data(leaf)
        a = np.asarray(leaf)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def settings_hash(settings: dict) -> str:
    """SHA-256 of the canonical JSON text of `settings` (sorted keys)."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file would be (mkstemp makes it private)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class ChunkStore:
    """Finished chunks of one run in `directory` (see the module docstring).

    `ChunkStore.open(directory, settings)` creates the directory and `run.json`, or checks
    that an existing `run.json` has the same settings hash and raises `SettingsMismatch`
    naming the differing settings otherwise.
    """

    def __init__(self, directory: Path, settings: dict, digest: str):
        self.directory = Path(directory)
        self.settings = settings
        self.hash = digest

    @classmethod
    def open(cls, directory, settings: dict) -> "ChunkStore":
        directory = Path(directory)
        digest = settings_hash(settings)
        run = directory / RUN_FILE
        if run.exists():
            old = json.loads(run.read_text())
            if old.get("settings_hash") != digest:
                old_flat, new_flat = _flatten(old.get("settings", {})), _flatten(_jsonable(settings))
                diff = sorted(k for k in set(old_flat) | set(new_flat) if old_flat.get(k) != new_flat.get(k))
                raise SettingsMismatch(
                    f"checkpoint directory {str(directory)!r} holds a run with different settings "
                    f"(differing: {', '.join(diff) or 'unknown'}; hash {old.get('settings_hash', '?')[:12]} != {digest[:12]}). "
                    "Use another directory, or delete it to start again; results of different settings are never mixed."
                )
        else:
            text = json.dumps({"settings_hash": digest, "settings": settings}, indent=2, sort_keys=True, default=str)
            _atomic_write(run, lambda f: f.write(text.encode()))
        return cls(directory, settings, digest)

    def path(self, speed_index: int, chunk_index: int) -> Path:
        return self.directory / CHUNK_DIR / f"s{speed_index:03d}_c{chunk_index:06d}.npz"

    def load(self, speed_index: int, chunk_index: int) -> dict[str, np.ndarray] | None:
        """The arrays of a finished chunk, or None if it is not there (or not readable)."""
        p = self.path(speed_index, chunk_index)
        if not p.exists():
            return None
        try:
            with np.load(p) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError):
            return None  # only possible for a file not written by this class; recompute it
        if str(data.pop("settings_hash")) != self.hash:
            raise SettingsMismatch(f"chunk file {str(p)!r} was written with different settings; refusing to mix results.")
        return data

    def save(self, speed_index: int, chunk_index: int, arrays: dict[str, np.ndarray]) -> Path:
        p = self.path(speed_index, chunk_index)
        _atomic_write(p, lambda f: np.savez(f, settings_hash=np.asarray(self.hash), **arrays))
        return p

    def finished(self) -> list[tuple[int, int]]:
        """(speed index, chunk index) of every finished chunk file."""
        out = []
        for p in sorted((self.directory / CHUNK_DIR).glob("s*_c*.npz")):
            s, c = p.stem.split("_")
            out.append((int(s[1:]), int(c[1:])))
        return out


def read_run(directory) -> dict:
    """The `run.json` of a run directory (settings and their hash)."""
    run = Path(directory) / RUN_FILE
    if not run.exists():
        raise FileNotFoundError(f"{str(directory)!r} is not a railjax run directory: no {RUN_FILE} in it.")
    return json.loads(run.read_text())


def _jsonable(value):
    return json.loads(json.dumps(value, default=str))


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
