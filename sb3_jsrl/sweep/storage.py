"""
A sweep's storage: a folder or an object-store URI (``s3://``, ``gs://``, anything ``pyarrow.fs.FileSystem.from_uri``
opens, as Ray itself does), laid out as ``<storage>/trials/<task>/<method>/seed_<n>/``; atomic writes and claims.
"""

import functools
import json
import os
import socket
import time
import uuid
from pathlib import Path
from typing import Any

RESULT = "result.json"
JSRL_STATE = "jsrl_state.json"
ERROR = "error.txt"
CLAIM = "claim.json"
#: A claim whose heartbeat is older than this is taken over (its holder died without releasing it).
STALE_CLAIM_SECONDS = 120.0
HEARTBEAT_SECONDS = 10.0
#: Object stores have no exclusive create: a claimant writes its claim, waits this long and reads it back (docs/sweep.md).
CLAIM_SETTLE_SECONDS = 2.0


class Storage:
    """
    Where a sweep's files live. Keys are ``/``-separated paths below the storage's root.

    :param location: a folder (local or a network mount) or a URI that ``pyarrow.fs.FileSystem.from_uri`` opens
        (``s3://bucket/prefix``, ``gs://bucket/prefix``, ``file:///abs/path``, with from_uri's query options such as
        ``?endpoint_override=host:port&scheme=http``)
    """

    def __init__(self, location: str | Path) -> None:
        try:
            import pyarrow.fs
        except ImportError as error:
            raise ImportError("sweep storage opens through pyarrow: pip install 'sb3-jsrl[sweep]'") from error

        text = str(location)
        if not text:
            raise ValueError("storage must be a folder or an object-store URI, got an empty string")
        self.location = text
        if "://" in text:
            uri = text
            if text.startswith("s3://") and "allow_delayed_open" not in text:
                # A small object then goes up in one PutObject, not a multipart upload of one part.
                uri += ("&" if "?" in text else "?") + "allow_delayed_open=true"
            try:
                self.filesystem, root = pyarrow.fs.FileSystem.from_uri(uri)
            except (ValueError, OSError) as error:
                raise ValueError(
                    f"storage {text!r}: pyarrow.fs cannot open this URI ({error}); expected a folder or a URI such as "
                    f"s3://bucket/prefix or gs://bucket/prefix"
                ) from error
        else:
            self.filesystem, root = pyarrow.fs.LocalFileSystem(), str(Path(text).resolve())
        self.root = root.rstrip("/")
        #: a local folder (``file://`` included): atomic renames and exclusive creates are available
        self.local = isinstance(self.filesystem, pyarrow.fs.LocalFileSystem)

    @property
    def portable(self) -> str:
        """The location as every process opens it: the absolute folder, or the URI as given."""
        return self.root if self.local and "://" not in self.location else self.location

    def path(self, key: str) -> str:
        """:return: the filesystem path of ``key`` (a real path for local storage)"""
        return f"{self.root}/{key}" if key else self.root

    def locate(self, key: str = "") -> str:
        """:return: ``key`` as the user names it: a path below the folder given, or a URI (without its query)"""
        base = self.location.split("?", 1)[0].rstrip("/") if "://" in self.location else self.location
        return f"{base}/{key}" if key else base

    def read_bytes(self, key: str) -> bytes | None:
        """:return: the content of ``key``, ``None`` if it does not exist"""
        try:
            with self.filesystem.open_input_stream(self.path(key)) as stream:
                return bytes(stream.read())
        except (FileNotFoundError, IsADirectoryError):
            return None

    def read_text(self, key: str) -> str | None:
        """:return: the text of ``key``, ``None`` if it does not exist"""
        content = self.read_bytes(key)
        return content.decode() if content is not None else None

    def write(self, key: str, data: str | bytes) -> None:
        """
        Write ``key`` so that an interrupted write leaves the old content or none: a temporary file renamed over it
        in a folder, one whole-object PUT on an object store (an object appears only once its upload completes).
        """
        content = data.encode() if isinstance(data, str) else data
        if self.local:
            path = Path(self.path(key))
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
            temporary.write_bytes(content)
            os.replace(temporary, path)
            return
        with self.filesystem.open_output_stream(self.path(key)) as stream:
            stream.write(content)

    def exists(self, key: str) -> bool:
        """:return: whether the file ``key`` exists"""
        import pyarrow.fs

        return bool(self.filesystem.get_file_info(self.path(key)).type == pyarrow.fs.FileType.File)

    def age(self, key: str) -> float | None:
        """:return: seconds since ``key`` was last written (by this host's clock), ``None`` if it does not exist"""
        import pyarrow.fs

        info = self.filesystem.get_file_info(self.path(key))
        if info.type != pyarrow.fs.FileType.File or info.mtime is None:
            return None
        return time.time() - info.mtime.timestamp()

    def remove(self, key: str) -> None:
        """Delete the file ``key`` if it exists."""
        try:
            self.filesystem.delete_file(self.path(key))
        except FileNotFoundError:
            pass

    def find(self, prefix: str, name: str) -> list[str]:
        """:return: the sorted keys of the files called ``name`` anywhere below ``prefix``"""
        import pyarrow.fs

        selector = pyarrow.fs.FileSelector(self.path(prefix), recursive=True, allow_not_found=True)
        start = len(self.root) + 1
        return sorted(
            info.path[start:]
            for info in self.filesystem.get_file_info(selector)
            if info.type == pyarrow.fs.FileType.File and info.base_name == name
        )


@functools.lru_cache(maxsize=16)
def _open(location: str) -> Storage:
    return Storage(location)


def open_storage(storage: "str | Path | Storage") -> Storage:
    """
    :param storage: a folder, an object-store URI, or an open ``Storage``
    :return: it as a ``Storage`` (one per URI and process: an S3 client is set up once)
    """
    if isinstance(storage, Storage):
        return storage
    if not isinstance(storage, (str, Path)):
        raise TypeError(f"storage must be a folder or a URI (str or Path), got {type(storage).__name__}")
    # Only URIs are cached: a relative folder depends on the working directory of the moment.
    return _open(str(storage)) if "://" in str(storage) else Storage(storage)


def trial_key(task: str, method: str, seed: int) -> str:
    """:return: the key of one trial's folder below the storage root"""
    return f"trials/{task}/{method}/seed_{seed}"


def trial_dir(storage: "str | Path | Storage", task: str, method: str, seed: int) -> str:
    """:return: the folder of one trial, as a path below the storage folder or as a URI"""
    return open_storage(storage).locate(trial_key(task, method, seed))


def read_result(storage: "str | Path | Storage", key: str) -> dict[str, Any] | None:
    """
    :param storage: the sweep's storage
    :param key: the trial's key (:func:`trial_key`)
    :return: the trial's result if its result.json is complete, else ``None``
    """
    text = open_storage(storage).read_text(f"{key}/{RESULT}")
    try:
        result = json.loads(text) if text is not None else None
    except json.JSONDecodeError:
        return None
    return result if isinstance(result, dict) and result.get("complete") is True else None


def record_failure(storage: Storage, key: str, attempt: int, text: str) -> None:
    """Add one failed attempt's traceback to the trial's error.txt."""
    previous = storage.read_text(f"{key}/{ERROR}") or ""
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    storage.write(f"{key}/{ERROR}", f"{previous}--- attempt {attempt}, {stamp}, {socket.gethostname()}\n{text.rstrip()}\n")


def _holder_is_dead(claim: dict[str, Any]) -> bool:
    if claim.get("host") != socket.gethostname():
        return False
    try:
        os.kill(int(claim["pid"]), 0)
    except ProcessLookupError:
        return True
    except (PermissionError, KeyError, ValueError, TypeError):
        return False
    return False


def _read_claim(storage: Storage, key: str) -> dict[str, Any] | None:
    text = storage.read_text(f"{key}/{CLAIM}")
    try:
        claim = json.loads(text) if text is not None else None
    except json.JSONDecodeError:
        return None
    return claim if isinstance(claim, dict) else None


def _is_live(storage: Storage, key: str) -> bool:
    """
    :return: whether the trial's claim is held: its heartbeat is within ``STALE_CLAIM_SECONDS`` of now (either
        side) and its process is not known to be dead
    """
    claim = _read_claim(storage, key)
    age = storage.age(f"{key}/{CLAIM}")
    # An unreadable claim is one being written (a folder's exclusive create comes before its content): held. A
    # heartbeat as far in the future as a stale one is in the past comes from a clock that is wrong: it would
    # otherwise be held until that time came.
    return age is not None and abs(age) < STALE_CLAIM_SECONDS and (claim is None or not _holder_is_dead(claim))


def acquire_claim(storage: Storage, key: str, owner: str) -> bool:
    """
    Claim a trial for one writer. A claim whose holder process is gone (same host) or whose heartbeat stopped more
    than ``STALE_CLAIM_SECONDS`` ago (any host) is taken over. In a folder ``claim.json`` is created exclusively; on
    an object store it is written, then read back after ``CLAIM_SETTLE_SECONDS`` (docs/sweep.md states the guarantee).

    :param storage: the sweep's storage
    :param key: the trial's key
    :param owner: the claimant's id (the sweep run's id), recorded in the claim
    :return: whether the caller holds the claim now
    """
    token = uuid.uuid4().hex
    content = json.dumps(
        {"owner": owner, "token": token, "host": socket.gethostname(), "pid": os.getpid(), "time": time.time()}
    )
    if not storage.local:
        return _acquire_object(storage, key, content, token)
    directory = Path(storage.path(key))
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / CLAIM
    for _ in range(2):
        try:
            descriptor = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            if _is_live(storage, key):
                return False
            # Renaming is atomic: of two processes taking over one stale claim, only one succeeds.
            stale = directory / f".stale-claim.{uuid.uuid4().hex}"
            try:
                os.rename(path, stale)
            except FileNotFoundError:
                pass
            else:
                stale.unlink()
            continue
        with os.fdopen(descriptor, "w") as file:
            file.write(content)
        return True
    return False


def _acquire_object(storage: Storage, key: str, content: str, token: str) -> bool:
    # Read, write, wait, read back. With read-after-write consistency (S3, GCS) two claimants can both hold only if
    # one's write landed more than CLAIM_SETTLE_SECONDS after its read; a claimant whose own read-to-written time
    # exceeds that gives up, so neither can. The first read only warms the connection: the read that counts is timed.
    if _is_live(storage, key):
        return False
    started = time.monotonic()
    if _is_live(storage, key):
        return False
    storage.write(f"{key}/{CLAIM}", content)
    if time.monotonic() - started > CLAIM_SETTLE_SECONDS:
        return False
    time.sleep(CLAIM_SETTLE_SECONDS)
    claim = _read_claim(storage, key)
    return claim is not None and claim.get("token") == token


def refresh_claim(storage: Storage, key: str, owner: str) -> None:
    """Heartbeat: mark the owner's claim as alive (a folder: its mtime; an object store: the claim written again)."""
    if storage.local:
        try:
            os.utime(storage.path(f"{key}/{CLAIM}"))
        except FileNotFoundError:
            pass
        return
    claim = _read_claim(storage, key)
    if claim is not None and claim.get("owner") == owner:
        storage.write(f"{key}/{CLAIM}", json.dumps({**claim, "time": time.time()}))


def release_claim(storage: Storage, key: str, owner: str) -> None:
    """
    :param storage: the sweep's storage
    :param key: the trial's key
    :param owner: release only a claim made by this owner
    """
    claim = _read_claim(storage, key)
    if claim is not None and claim.get("owner") == owner:
        storage.remove(f"{key}/{CLAIM}")
