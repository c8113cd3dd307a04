"""Output folders that appear whole or not at all.

Results are written into a hidden temporary sibling folder, then moved into place with one
`rename`.  On Linux renaming a folder onto an existing non-empty folder fails, so of two runs racing
into the same folder one wins and the other fails cleanly; neither leaves a half-written folder.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from hiscli.errors import InputError

RUNS = Path("runs")  # where interactive runs go by default; `make all` names its folders under results/


def fresh_folder(command: str, label: str = "", root: Path = RUNS, now: datetime | None = None) -> Path:
    """`root/<command>-<label>-<YYYYmmdd-HHMMSS>`, with `-2`, `-3`, ... if that exists: a default --out
    that never collides with an earlier run (nor with `make all`'s results/)."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    label = re.sub(r"[^A-Za-z0-9_.+-]+", "-", label).strip("-.")[:60]
    base = "-".join(x for x in (command, label, stamp) if x)
    out, n = root / base, 1
    while out.exists():
        n += 1
        out = root / f"{base}-{n}"
    return out


def check_target(out: Path, force: bool) -> None:
    """Refuse early (before any work) to overwrite an existing folder without --force, and with --force
    anything but one earlier output folder (never a folder of output folders, e.g. results/predict)."""
    if out.exists() and not force:
        raise InputError(str(out), "output folder exists (use --force to replace it)")
    if out.exists() and not out.is_dir():
        raise InputError(str(out), "exists and is not a folder")
    if out.exists() and not (out / "summary.json").exists():
        inner = next(iter(sorted(out.glob("*/**/summary.json"))), None)
        if inner is not None:
            raise InputError(str(out), f"holds other output folders ({inner.parent}): --force replaces one "
                                       "output folder, not a folder of them; name the one to replace")


@contextmanager
def atomic_output(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder; on success move it to `out` (replacing it only with `force`)."""
    out = Path(out)
    check_target(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; results are for everyone who may read
    try:
        yield tmp
        _commit(tmp, out, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _commit(tmp: Path, out: Path, force: bool) -> None:
    old = None
    if out.exists():
        if not force:
            raise InputError(str(out), "output folder appeared while this run was writing (another run won)")
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        try:
            os.rename(out, old)
        except FileNotFoundError:  # another --force run moved it aside first: race it for the slot
            old = None
    try:
        os.rename(tmp, out)
    except OSError:
        if old is not None and not out.exists():
            os.rename(old, out)
        raise InputError(str(out), "output folder appeared while this run was writing (another run won)") \
            from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
