"""Outputs of the kdf commands: paths checked before the work starts, files written whole
or not at all (a temporary name in the same folder, renamed when complete), strict JSON.

A failure of the machine (a full disk, a folder that cannot be written) is a
``ResourceError``: one line naming the resource, exit code 1. Bad input stays an
``InputError`` (exit 2)."""
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from kdf_sim.common.validation import InputError, shown


class ResourceError(OSError):
    """The machine failed kdf (disk full, folder not writable, port taken): ``str()`` is the
    one line shown to the user."""


def output_file(path: str | os.PathLike, field: str) -> Path:
    """``path`` as a file kdf may write, checked before any work: not a folder, its folder
    existing (or creatable) and writable. InputError naming ``field`` otherwise."""
    target = Path(path)
    try:
        if target.is_dir():
            raise InputError(field, f'{target} is a folder, not a file')
    except OSError as error:  # a name too long for the file system, say
        raise InputError(field, f'{shown(str(target))}: {error.strerror}') from None
    output_folder(target.parent if str(target.parent) else Path('.'), field)
    if target.exists() and not os.access(target, os.W_OK):
        raise InputError(field, f'{target} cannot be written (no permission)')
    return target


def output_folder(path: str | os.PathLike, field: str) -> Path:
    """``path`` as a folder kdf writes into, created if missing; InputError naming ``field``
    if it is a file or cannot be created or written."""
    folder = Path(path)
    try:
        folder.exists()
    except OSError as error:  # a name too long for the file system, say
        raise InputError(field, f'{shown(str(folder))}: {error.strerror}') from None
    if folder.exists() and not folder.is_dir():
        raise InputError(field, f'{folder} is a file, not a folder')
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(field, f'{folder} cannot be created: {error.strerror}') from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(field, f'{folder} cannot be written (no permission)')
    return folder


@contextmanager
def written(path: str | os.PathLike, mode: str = 'w') -> Iterator[IO]:
    """An open temporary file beside ``path`` that becomes ``path`` when the block ends
    without an error (flushed and synced first); on any error it is removed and ``path`` is
    left as it was. A failed write of the machine raises ResourceError."""
    target = Path(path)
    binary = 'b' in mode
    options = {} if binary else {'encoding': 'utf-8', 'newline': ''}
    if target.exists() and not target.is_file():
        # A device or a pipe (/dev/null, /dev/full, a FIFO): written in place, never replaced.
        try:
            with open(target, mode, **options) as stream:
                yield stream
                stream.flush()
        except OSError as error:
            raise ResourceError(f'{target}: cannot be written: {error.strerror or error}') \
                from None
        return
    try:
        descriptor, temporary = tempfile.mkstemp(prefix=f'.{target.name}.', suffix='.tmp',
                                                 dir=target.parent if str(target.parent) else '.')
    except OSError as error:
        raise ResourceError(f'{target}: cannot be written: {error.strerror or error}') from None
    try:
        with os.fdopen(descriptor, mode, **options) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        # mkstemp makes the file private (0600): give it the mode any new file would get.
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except OSError as error:
        _remove(temporary)
        raise ResourceError(f'{target}: cannot be written: {error.strerror or error}') from None
    except BaseException:
        _remove(temporary)
        raise


def write_file(path: str | os.PathLike, write: Callable[[IO], Any], mode: str = 'w') -> Path:
    """Writes ``path`` whole or not at all: ``write(stream)`` fills the temporary file."""
    with written(path, mode) as stream:
        write(stream)
    return Path(path)


def finite_json(value: Any) -> Any:
    """``value`` with every NaN or infinite float as None (JSON has no such numbers), numpy
    scalars and arrays as Python numbers and lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(item) for item in value]
    if hasattr(value, 'tolist'):  # numpy scalars and arrays
        return finite_json(value.tolist())
    return value


def dumps(value: Any) -> str:
    """Strict JSON of ``value`` (``finite_json``): what any JSON reader takes."""
    return json.dumps(finite_json(value), allow_nan=False)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
