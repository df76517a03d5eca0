"""The per-cell store of a study: every finished cell is one file, written the moment it arrives.

Layout of a store directory::

    manifest.json        the study's config and fingerprint (a resumed run must match it)
    cell-000000.npz      one finished cell: its result fields as arrays (numpy .npz, no pickle)
    cell-000017.npz      ...

Why files per cell rather than region writes into one netCDF / zarr array: a cell is written
exactly once, by the one process gathering results, with write-to-temporary + fsync +
``os.replace``.  The rename is atomic, so after a crash, SIGKILL or power cut a cell file is
either complete or absent -- never half-written -- and the set of files *is* the record of what
finished.  Nothing has to be pre-allocated for variable-size outputs (the located jumps), and
consolidation into one Dataset at the end is cheap (the cells are small summaries).  Floats
round-trip bit for bit.
"""
from __future__ import annotations

import io
import json
import os
import re
from pathlib import Path

import numpy as np

from hypoid._version import __version__
from hypoid.model.errors import ValidationError

MANIFEST = "manifest.json"
_CELL = re.compile(r"^cell-(\d{6,})\.npz$")


class CellStore:
    """A directory of finished cells for one study (see the module docstring)."""

    def __init__(self, path: Path, n_cells: int):
        self.path = Path(path)
        self.n_cells = n_cells

    @classmethod
    def open(cls, path, study, resume: bool = False) -> "CellStore":
        """Create the store for ``study``, or with ``resume`` reopen it (same study only).

        Without ``resume`` an existing store that already holds cells is an error rather than
        silently overwritten: those cells may be hours of work.
        """
        path = Path(path)
        manifest = path / MANIFEST
        fp = study.fingerprint()
        if path.exists() and not path.is_dir():
            raise ValidationError("store", f"{str(path)!r} exists and is not a directory")
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
            except (OSError, ValueError) as err:
                raise ValidationError("store", f"{str(manifest)!r} is unreadable ({err})") from None
            if old.get("fingerprint") != fp:
                raise ValidationError("resume" if resume else "store",
                                      f"{str(path)!r} holds a different study (fingerprint {old.get('fingerprint')}, "
                                      f"this one {fp}); use another store or remove it")
            store = cls(path, study.n_cells)
            for stale in path.glob(".cell-*.tmp"):  # a write cut short by a crash: never counted
                stale.unlink(missing_ok=True)
            if not resume and store.done():
                raise ValidationError("store", f"{str(path)!r} already holds {len(store.done())} finished cells of "
                                               "this study; pass resume to continue it, or remove it")
            return store
        path.mkdir(parents=True, exist_ok=True)

        _atomic_write(manifest, json.dumps({"fingerprint": fp, "n_cells": study.n_cells,
                                            "hypoid_version": __version__, "study": study.to_config()}).encode())
        return cls(path, study.n_cells)

    def cell_path(self, i: int) -> Path:
        return self.path / f"cell-{i:06d}.npz"

    def done(self) -> set[int]:
        """Indices of finished cells (complete files only: partial writes have other names)."""
        out = set()
        for name in os.listdir(self.path):
            m = _CELL.match(name)
            if m and int(m.group(1)) < self.n_cells:
                out.add(int(m.group(1)))
        return out

    def write(self, i: int, cell: dict) -> None:

        buf = io.BytesIO()
        np.savez(buf, **{k: np.asarray(v) for k, v in cell.items()})
        _atomic_write(self.cell_path(i), buf.getvalue())

    def read(self, i: int) -> dict:
        with np.load(self.cell_path(i), allow_pickle=False) as z:
            return {k: (z[k].item() if z[k].ndim == 0 else z[k]) for k in z.files}

    def read_all(self) -> dict[int, dict]:
        return {i: self.read(i) for i in sorted(self.done())}


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


__all__ = ["CellStore"]
