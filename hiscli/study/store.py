"""The point cache of a study: every point's result under the hash of its inputs, append-only.

It lives in a hidden sibling of the output folder (`.DIR.study/points.jsonl`), which survives a killed
run; the output folder itself appears whole at the end.  One JSON line per point, written by the client
alone and flushed to disk per chunk, so a kill loses at most the chunk in flight (a torn last line is
skipped when read).  A point's key hashes the code fingerprint, the base config, the setup, the task, the
point's values and its seed: change any of them and the point is computed afresh.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from functools import lru_cache
from pathlib import Path

from hiscli import __version__


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 over the hiscli package's sources: workers and cache entries must match the client's."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def point_key(common: str, point: dict) -> str:
    """`common` is the digest of what all points share (code, base, setup, task)."""
    return digest([common, point["values"], point["seed"]])


def work_folder(out: Path) -> Path:
    return out.parent / f".{out.name}.study"


class PointStore:
    """Append-only JSON lines {key, index, result}; `computed` counts the points this run added."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "points.jsonl"
        self.results: dict[str, dict] = {}
        self.computed = 0
        if self.path.exists():
            with open(self.path, encoding="utf-8") as fh:
                for line in fh:
                    try:
                        rec = json.loads(line)
                        self.results[rec["key"]] = rec["result"]
                    except (json.JSONDecodeError, KeyError, TypeError):
                        continue  # a line torn by a kill
        self._fh = open(self.path, "a", encoding="utf-8")
        if self._fh.tell() and not self.path.read_bytes().endswith(b"\n"):
            self._fh.write("\n")  # end a torn line, so the next record starts on its own

    def __contains__(self, key: str) -> bool:
        return key in self.results

    def add_many(self, rows: list[tuple[int, str, dict]]) -> None:
        lines = []
        for index, key, result in rows:
            self.results[key] = result
            lines.append(json.dumps({"key": key, "index": index, "result": result}) + "\n")
        self._fh.write("".join(lines))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.computed += len(rows)

    def close(self) -> None:
        self._fh.close()

    def remove(self) -> None:
        self.close()
        shutil.rmtree(self.folder, ignore_errors=True)
