"""Open an SSP (a .ssp zip, an unpacked folder or one .ssd file) and write a .ssp.

An SSP holds `SystemStructure.ssd` and may hold variants, other `.ssd` files beside it;
a variant is chosen by its name without `.ssd`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
import zlib
from pathlib import Path
from typing import Iterator

from .errors import UserError

DEFAULT_SSD = "SystemStructure.ssd"
# fixed date: the same inputs give a byte-identical archive
ZIP_DATE = (2013, 1, 1, 0, 0, 0)


def _ssd_in(folder: Path, variant: str | None, shown: Path) -> Path:
    name = f"{variant}.ssd" if variant else DEFAULT_SSD
    ssd = folder / name
    if not ssd.is_file():
        found = sorted(p.stem for p in folder.glob("*.ssd"))
        hint = "" if found or shown == folder else "; a damaged or truncated archive, or not an SSP?"
        raise UserError(f"{shown}: has no {name} (system descriptions there: {found or 'none'}{hint})")
    return ssd


def _unpack(archive_path: Path, folder: Path) -> None:
    """Every member of the zip into `folder`; a damaged member is a UserError naming it."""
    try:
        with zipfile.ZipFile(archive_path) as archive:
            members = archive.infolist()
            for member in members:
                if member.filename.startswith("/") or ".." in Path(member.filename).parts:
                    raise UserError(f"{archive_path}: unsafe member name {member.filename!r}")
            for member in members:
                try:
                    archive.extract(member, folder)
                except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as error:
                    raise UserError(f"{archive_path}: damaged archive: member {member.filename!r}: {error}") from None
    except zipfile.BadZipFile as error:
        raise UserError(f"{archive_path}: damaged archive: {error}") from None


def _show_as_archive(error: UserError, folder: Path, archive_path: Path) -> None:
    """Write the temporary folder's paths in the error's message as paths inside the archive
    (`build/nao_kick.ssp/SystemStructure.ssd:12`, as Python names files inside a zip)."""
    if len(error.args) == 1 and isinstance(error.args[0], str):
        error.args = (error.args[0].replace(f"{folder}{os.sep}", f"{archive_path}{os.sep}"),)


@contextlib.contextmanager
def open_ssp(path: Path, variant: str | None = None) -> Iterator[Path]:
    """The .ssd to read; a zipped .ssp is unpacked into a temporary folder for the duration.
    A UserError raised while it is open names the files inside the archive, not the folder."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: no such SSP file or folder")
    if path.is_dir():
        yield _ssd_in(path, variant, path)
    elif path.suffix == ".ssd":
        if variant:
            raise UserError(f"{path}: a variant is chosen inside an .ssp or a folder, not with one .ssd file")
        yield path
    else:
        if not zipfile.is_zipfile(path):
            raise UserError(f"{path}: not an SSP archive (a zip file), an SSP folder or an .ssd file")
        with tempfile.TemporaryDirectory(prefix="naokick_ssp_") as tmp:
            folder = Path(tmp)
            _unpack(path, folder)
            try:
                yield _ssd_in(folder, variant, path)
            except UserError as error:
                _show_as_archive(error, folder, path)
                raise


def write_ssp(target: Path, files: dict[str, Path]) -> Path:
    """Zip `files` ({name inside the archive: source file}) into `target`, sorted, fixed dates."""
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".ssp.partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, ZIP_DATE)
            # an FMU is a zip already: stored as it is
            info.compress_type = zipfile.ZIP_STORED if name.endswith(".fmu") else zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, files[name].read_bytes())
    partial.replace(target)
    return target
