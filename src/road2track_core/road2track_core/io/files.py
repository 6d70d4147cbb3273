"""Where every command opens its files (no rclpy): inputs checked, outputs never clobber them.

* :func:`check_input` — the file exists, is a regular file, is not larger than a command reads.
* :func:`check_outputs` — before any work starts: each output resolves to a path that is not an
  input (same inode or same resolved path), not inside an input folder (where asked), not one
  of the other outputs, and its folder exists or can be created and is writable (probed with a
  real temporary file, so a read-only file system is found too).
* :func:`atomic_path` / :func:`atomic_write_text` / :func:`atomic_write_bytes` — write through
  a temporary file in the same folder, ``fsync``, rename over the target, ``fsync`` the folder:
  a reader never sees half a file and a failure leaves the old file as it was.
* :class:`OutputSet` — several outputs of one run as a set: each (file or folder) is written to a
  temporary beside its target and only :meth:`OutputSet.commit` renames them all into place; a
  failure before that replaces none of the existing files (all or nothing). A folder replaces
  the old one by an atomic exchange (``renameat2``), so a crash leaves the old or the new folder.
* :func:`check_own_folder` / :func:`write_manifest` — an output folder a command fills with
  names of its own choosing (``demo -o DIR``, a report's ``X_files/``) is used only if it does
  not exist, is empty, or holds nothing but what the same command wrote there earlier, as its
  manifest (:data:`MANIFEST`, every file with its size and SHA-256) says; anything else in it
  (a user's ``notes.txt``, a file changed since) makes the command refuse the folder. A command
  never deletes or overwrites a file it did not write.
* :func:`iter_text_lines` — lines of a text file read with a bounded line length (a 1 GB file
  without a newline costs 1 MB, not 1 GB) and UTF-8 errors that name the file and line.
* :func:`shorten` — bound the length of anything echoed in an error message.

The errors are :class:`FileCheckError` (also a ``ValueError``), so commands that print
``ValueError`` as one line and exit 2 need nothing new.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
import contextlib
import ctypes
import errno
import hashlib
import json
import os
from pathlib import Path
import re
import shutil
import tempfile

from road2track_core.errors import ConfigError, Error  # noqa: F401 - Error: the tree's base
from road2track_core.text import shorten  # noqa: F401 - the one message shortener, named here too

#: Longest text line :func:`iter_text_lines` reads by default [bytes].
MAX_LINE_BYTES = 1 << 20


class FileCheckError(ConfigError):
    """An input cannot be read as given, or an output would clobber an input or cannot be made."""


class WriteError(Error, OSError):
    """An output could not be written (a full disk, a read-only file system); nothing is left."""


#: The manifest a command writes into an output folder it fills: what it wrote there.
MANIFEST = '.road2track-manifest.json'


def format_size(n: int) -> str:
    """Return ``n`` bytes as ``12 B``, ``3.4 MB``, ``1.0 GB``."""
    for unit, scale in (('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
        if n >= scale:
            return f'{n / scale:.1f} {unit}'
    return f'{n} B'


def fsync_dir(folder: str | os.PathLike) -> None:
    """Make new directory entries in ``folder`` durable (POSIX); ignore where unsupported."""
    try:
        fd = os.open(Path(folder), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def check_input(path: str | os.PathLike, what: str = 'input',
                max_bytes: int | None = None) -> Path:
    """Return ``path`` if it is a readable regular file of at most ``max_bytes``.

    :param what: how the message names the file (``'reference'``, ``'--plan'``).
    :raises FileNotFoundError: no such file.
    :raises FileCheckError: a folder or a device, or larger than ``max_bytes``.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f'no such {what} file: {p}')
    if p.is_dir():
        raise FileCheckError(f'{what} {p}: is a folder, expected a file')
    if not p.is_file():
        raise FileCheckError(f'{what} {p}: not a regular file')
    size = p.stat().st_size
    if max_bytes is not None and size > max_bytes:
        raise FileCheckError(f'{what} {p}: {format_size(size)}, more than the '
                             f'{format_size(max_bytes)} this command reads; is it the right '
                             'file?')
    if not os.access(p, os.R_OK):
        raise FileCheckError(f'{what} {p}: not readable (permissions)')
    return p


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Return True if ``a`` and ``b`` name the same file (same inode, or same resolved path)."""
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return Path(a).resolve() == Path(b).resolve()


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def _writable_folder(folder: Path, what: str, out: Path) -> None:
    """Raise unless ``folder`` (or its nearest existing ancestor) takes a new file."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise FileCheckError(f'{what} {out}: {probe} is not a folder')
    try:
        fd, tmp = tempfile.mkstemp(dir=probe, prefix='.road2track-probe-')
    except OSError as e:
        raise FileCheckError(f'{what} {out}: folder {probe} is not writable '
                             f'({e.strerror or e})') from e
    os.close(fd)
    os.unlink(tmp)


def check_outputs(outputs: Iterable[tuple[str, str | os.PathLike | None]],
                  inputs: Iterable[str | os.PathLike] = (),
                  input_folders: Iterable[str | os.PathLike] = ()) -> list[Path]:
    """Refuse outputs that would overwrite an input or cannot be written; call before any work.

    :param outputs: ``(what, path)`` pairs, e.g. ``('-o', 'plan.mcap')``; None paths are
        skipped. An output may be a folder the command fills (its files are then checked
        against the inputs too).
    :param inputs: the files the command reads.
    :param input_folders: folders the command reads; no output may be one of them or inside.
    :returns: the outputs as :class:`~pathlib.Path` (None ones left out), in order.
    :raises FileCheckError: an output is an input, inside an input folder, given twice,
        an existing folder where a file is expected, or its folder cannot take a new file.
    """
    ins = [Path(p) for p in inputs]
    folders = [Path(p) for p in input_folders]
    checked: list[tuple[str, Path]] = []
    for what, path in outputs:
        if path is None or str(path) == '':
            continue
        out = Path(path)
        for inp in ins:
            if same_file(out, inp):
                raise FileCheckError(f'{what} {out}: is the input {inp}; choose another file '
                                     '(an input is never overwritten)')
        for folder in folders:
            if _inside(out, folder):
                raise FileCheckError(f'{what} {out}: is inside the input folder {folder}; '
                                     'write the output elsewhere (an input folder is never '
                                     'written to)')
        for other_what, other in checked:
            if same_file(out, other):
                raise FileCheckError(f'{what} {out}: is also the output of {other_what}; '
                                     'give each output its own file')
        if out.is_dir():
            raise FileCheckError(f'{what} {out}: is a folder, expected a file name')
        _writable_folder(out.parent, what, out)
        checked.append((what, out))
    return [p for _, p in checked]


def check_output_folder(what: str, folder: str | os.PathLike,
                        inputs: Iterable[str | os.PathLike] = (),
                        input_folders: Iterable[str | os.PathLike] = ()) -> Path:
    """Refuse a folder of outputs that is, holds or lies inside an input (see check_outputs).

    :raises FileCheckError: see :func:`check_outputs`; also a file where the folder should be.
    """
    out = Path(folder)
    for inp in inputs:
        if _inside(Path(inp), out):
            raise FileCheckError(f'{what} {out}: holds the input {inp}; write the output '
                                 'elsewhere (an input folder is never written to)')
    for f in input_folders:
        if _inside(out, Path(f)) or _inside(Path(f), out):
            raise FileCheckError(f'{what} {out}: overlaps the input folder {f}; write the '
                                 'output elsewhere (an input folder is never written to)')
    if out.exists() and not out.is_dir():
        raise FileCheckError(f'{what} {out}: is a file, expected a folder')
    _writable_folder(out, what, out)
    return out


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is fsync'ed and renamed to ``path``.

    For writers that take a file name (an MCAP writer, ``savefig``, ``to_csv``). On an error
    the temporary file is removed and ``path`` is left as it was. Missing folders are created.

    :raises WriteError: the disk is full, the file system read-only or failing (the message
        names the file; the temporary is gone, the old file kept).
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        # the target's suffix is kept: writers such as savefig choose the format by it
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f'.{target.name}.',
                                    suffix=f'.tmp{target.suffix}')
    except OSError as e:
        raise _write_error(target, e) from e
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, 'rb+') as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, target)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        if e.errno in _WRITE_ERRNOS and not isinstance(e, WriteError):
            raise _write_error(target, e) from e
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(target.parent)


#: errno values that mean "this output cannot be written here" (not a bug, not an input).
_WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EFBIG, errno.EACCES,
                 errno.EPERM)


def _write_error(target: Path, e: OSError) -> WriteError:
    m = re.match(r'^\.(.+?)\.r2t\d+\.', target.name)  # an OutputSet temporary: its target
    if m is not None:
        target = target.with_name(m.group(1))
    what = 'the disk is full' if e.errno in (errno.ENOSPC, errno.EDQUOT) else (
        e.strerror or str(e))
    err = WriteError(f'cannot write {target}: {what}; nothing was written (an old file of '
                     'that name is kept)')
    err.errno = e.errno
    return err


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: ``renameat2`` flag: swap two existing paths atomically (Linux 3.15+, glibc 2.28+).
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def exchange_paths(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Swap ``a`` and ``b`` (both existing) in one atomic step; return False where unsupported.

    :raises OSError: the exchange is supported but failed (permissions, another file system).
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EXDEV, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, f'cannot exchange {a} and {b}: {os.strerror(err)}')


def _tmp_prefix(target: Path) -> str:
    return f'.{target.name}.r2t{os.getpid()}.'


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_stale_temporaries(target: str | os.PathLike) -> list[Path]:
    """Remove what a killed :class:`OutputSet` left beside ``target``; return what was removed.

    Temporaries carry their writer's process id; only those of processes no longer running
    are removed, so a concurrent run writing the same target is not disturbed.
    """
    target = Path(target)
    pattern = re.compile(re.escape(f'.{target.name}.r2t') + r'(\d+)\..*\.(tmp.*|old)$')
    removed = []
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return removed
    for p in entries:
        m = pattern.match(p.name)
        if m is None or _pid_alive(int(m.group(1))):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        removed.append(p)
    return removed


def _fsync_tree(folder: Path) -> None:
    for p in sorted(folder.rglob('*')):
        if p.is_file():
            with open(p, 'rb') as f:
                os.fsync(f.fileno())
    fsync_dir(folder)


class OutputSet:
    """The outputs of one run, written as a set: all replace the old files, or none does.

    Use as a context manager; :meth:`file` and :meth:`folder` return temporaries beside the
    targets to write to. On leaving the block without an error every temporary is fsync'ed
    and renamed over its target, in the order asked for (folders by an atomic exchange with
    the old folder); on an error every temporary is removed and the targets stay as they were.

    If a rename itself fails part way (rare: a file system gone read-only), the targets
    already replaced are put back from hard-linked backups where the file system allows.
    """

    def __init__(self) -> None:
        self._items: list[tuple[Path, Path, bool]] = []  # (temporary, target, is_folder)
        self._commands: dict[Path, str] = {}  # folder temporary -> the command its manifest names
        self.committed = False

    def file(self, target: str | os.PathLike) -> Path:
        """Return a temporary file path beside ``target`` (its suffix kept, for savefig)."""
        target = Path(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(target)
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=_tmp_prefix(target),
                                    suffix=f'.tmp{target.suffix}')
        os.close(fd)
        self._items.append((Path(name), target, False))
        return Path(name)

    def folder(self, target: str | os.PathLike, command: str | None = None) -> Path:
        """Return an empty temporary folder beside ``target`` to fill.

        :param command: the command writing it: ``target`` must then hold nothing but an
            earlier output of that command (:func:`check_own_folder`), and the new folder gets
            its :data:`MANIFEST`. Without it the old folder is replaced whatever it holds.
        :raises FileCheckError: ``target`` holds files ``command`` did not write.
        """
        target = Path(target)
        if command is not None:
            check_own_folder('output', target, command)
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(target)
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=_tmp_prefix(target),
                                    suffix='.tmp'))
        self._items.append((tmp, target, True))
        if command is not None:
            self._commands[tmp] = command
        return tmp

    def discard(self) -> None:
        """Remove every temporary; the targets stay as they were."""
        for tmp, _, is_folder in self._items:
            if is_folder:
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
        self._items = []

    def commit(self) -> list[Path]:
        """Rename every temporary over its target; return the targets.

        :raises OSError: a temporary could not be made durable or renamed (nothing replaced,
            or what was replaced restored).
        """
        mode = 0o644 & ~_umask()
        try:
            for tmp, target, is_folder in self._items:
                if is_folder:
                    if tmp in self._commands:  # checked again: a file added meanwhile stays
                        check_own_folder('output', target, self._commands[tmp])
                        write_manifest(tmp, self._commands[tmp])
                    os.chmod(tmp, 0o755 & ~_umask())
                    _fsync_tree(tmp)
                else:
                    with open(tmp, 'rb+') as f:
                        os.fsync(f.fileno())
                    os.chmod(tmp, mode)
        except BaseException:
            self.discard()
            raise
        done: list[tuple[Path, Path, Path | None, bool]] = []  # (tmp, target, backup, folder)
        try:
            for tmp, target, is_folder in self._items:
                if is_folder:
                    done.append((tmp, target, self._replace_folder(tmp, target), True))
                else:
                    backup = self._backup(target)
                    os.replace(tmp, target)
                    done.append((tmp, target, backup, False))
        except BaseException:
            self._restore(done)
            self.discard()
            raise
        for _, target, backup, is_folder in done:
            if backup is not None:
                if is_folder:
                    shutil.rmtree(backup, ignore_errors=True)
                else:
                    backup.unlink(missing_ok=True)
            fsync_dir(target.parent)
        self.committed = True
        targets = [t for _, t, _ in self._items]
        self._items = []
        return targets

    @staticmethod
    def _backup(target: Path) -> Path | None:
        if not target.is_file():
            return None
        backup = target.with_name(f'{_tmp_prefix(target)}backup.old')
        backup.unlink(missing_ok=True)
        try:
            os.link(target, backup)
        except OSError:
            return None
        return backup

    @staticmethod
    def _replace_folder(tmp: Path, target: Path) -> Path | None:
        """Put folder ``tmp`` at ``target``; return where the old folder now is (or None)."""
        if not target.exists():
            os.rename(tmp, target)
            return None
        if not target.is_dir():
            raise FileCheckError(f'{target}: is a file, expected a folder')
        if exchange_paths(tmp, target):
            return tmp  # the old folder now has the temporary's name
        old = Path(tempfile.mkdtemp(dir=target.parent, prefix=_tmp_prefix(target),
                                    suffix='.old'))
        os.rmdir(old)
        os.rename(target, old)  # no atomic exchange here: a moment without the folder
        os.rename(tmp, target)
        return old

    @staticmethod
    def _restore(done: list[tuple[Path, Path, Path | None, bool]]) -> None:
        for tmp, target, backup, is_folder in reversed(done):
            with contextlib.suppress(OSError):
                if is_folder:
                    if backup is None:
                        os.rename(target, tmp)
                    elif exchange_paths(backup, target):
                        pass
                    else:
                        os.rename(target, tmp)
                        os.rename(backup, target)
                elif backup is not None:
                    os.replace(backup, target)
                else:
                    os.replace(target, tmp)

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def _tree(folder: Path) -> Iterator[Path]:
    """Yield every entry below ``folder`` that is not a plain folder (files, links, devices)."""
    for p in sorted(folder.rglob('*')):
        if p.is_symlink() or not p.is_dir():
            if p.relative_to(folder).as_posix() != MANIFEST:
                yield p


def write_manifest(folder: str | os.PathLike, command: str) -> Path:
    """Write :data:`MANIFEST` into ``folder``: every file in it, with size and SHA-256.

    Call when ``command`` has written the folder (also after a failure, for what it wrote):
    a later run of the same command may then replace the folder (:func:`check_own_folder`).
    """
    folder = Path(folder)
    entries = {p.relative_to(folder).as_posix(): {'bytes': p.stat().st_size, 'sha256': _sha256(p)}
               for p in _tree(folder) if p.is_file() and not p.is_symlink()}
    doc = {'written_by': f'road2track {command}', 'files': entries}
    return atomic_write_text(folder / MANIFEST, json.dumps(doc, indent=1, sort_keys=True) + '\n')


def _foreign_files(folder: Path, command: str) -> list[str]:
    """Return the files in ``folder`` that ``command`` did not write there (by its manifest)."""
    listed: dict = {}
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding='utf-8'))
        if doc.get('written_by') == f'road2track {command}':
            listed = dict(doc.get('files') or {})
    except (OSError, ValueError, AttributeError, TypeError):
        listed = {}
    foreign = []
    for p in _tree(folder):
        name = p.relative_to(folder).as_posix()
        entry = listed.get(name)
        if (not isinstance(entry, dict) or p.is_symlink() or not p.is_file()
                or entry.get('bytes') != p.stat().st_size or entry.get('sha256') != _sha256(p)):
            foreign.append(name)
    if not listed and (folder / MANIFEST).exists() and not foreign:
        foreign.append(MANIFEST)  # another command's manifest, or a damaged one
    return foreign


def check_own_folder(what: str, folder: str | os.PathLike, command: str) -> bool:
    """Refuse an output folder that holds anything ``command`` did not write there itself.

    :param what: the option that names the folder (``'-o'``).
    :returns: True if the folder exists and holds an earlier output of ``command`` (to be
        replaced as a whole), False if it does not exist or is empty.
    :raises FileCheckError: a file where the folder should be, or a folder holding files
        the command did not write (or that changed since): they are named, nothing is touched.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FileCheckError(f'{what} {folder}: is a file, expected a folder')
    if not folder.is_dir():
        return False
    try:
        if not any(folder.iterdir()):
            return False
        foreign = _foreign_files(folder, command)
    except OSError as e:
        raise FileCheckError(f'{what} {folder}: cannot be read ({e.strerror or e})') from e
    if foreign:
        shown = ', '.join(foreign[:3]) + (f' and {len(foreign) - 3} more' if len(foreign) > 3
                                          else '')
        raise FileCheckError(f'{what} {folder}: the folder holds files road2track {command} did '
                             f'not write ({shown}); choose a new folder (a user\'s files are '
                             'never overwritten or deleted)')
    return True


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = 'utf-8') -> Path:
    """Write ``text`` to ``path`` through a temporary file (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, 'w', encoding=encoding, newline='') as f:
        f.write(text)
    return Path(path)


def iter_text_lines(path: str | os.PathLike, max_line_bytes: int = MAX_LINE_BYTES,
                    what: str = '') -> Iterator[tuple[int, str]]:
    """Yield ``(line_number, line)`` of a UTF-8 text file, line ends kept.

    A byte order mark at the start is dropped (as ``utf-8-sig``, as the MSDV reader does).

    Memory stays bounded by ``max_line_bytes`` whatever the file holds.

    :raises FileCheckError: a line is longer than ``max_line_bytes``, holds NUL bytes, or is not
        UTF-8 (the message names the file, the line and the byte).
    """
    label = f'{what} {path}' if what else str(path)
    with open(path, 'rb') as f:
        for lineno, raw in enumerate(iter(lambda: f.readline(max_line_bytes + 1), b''),
                                     start=1):
            if len(raw) > max_line_bytes:
                raise FileCheckError(f'{label}: line {lineno} is longer than '
                                     f'{format_size(max_line_bytes)}; expected a text file')
            if b'\0' in raw:
                raise FileCheckError(f'{label}: line {lineno} holds NUL bytes; expected a text '
                                     'file')
            try:  # a byte order mark (Excel's "CSV UTF-8") is not part of the text
                yield lineno, raw.decode('utf-8-sig' if lineno == 1 else 'utf-8')
            except UnicodeDecodeError as e:
                raise FileCheckError(f'{label}: line {lineno}, byte {e.start + 1}: not UTF-8 '
                                     f'text ({shorten(raw[e.start:e.start + 4])})') from None
