"""The one way the package's command-line writers write a file: the discipline of basin's
engine/io/output_file.hpp, for `python -m basin.report` and `python -m basin.sensitivity` run on
their own (when `basin report` or `basin sensitivity` runs them, basin has claimed the output
and passes the descriptor of its temporary, so these rules are the engine's).

`write(path, produce, ...)`:
  * refuses (OutputRefused, exit 2), before `produce` runs: an empty name; `-` unless stdout is
    allowed; an output that is one of the inputs (by device and inode: through symbolic and hard
    links too); a directory, device, FIFO or socket (through a link too); a path whose directory
    does not exist; an existing file without overwrite; an output another process writes (it
    holds `<path>.lock`, an flock(2));
  * calls produce(fh) with a file object on the temporary `<path>.tmp`, created with
    O_CREAT | O_EXCL | O_NOFOLLOW after a stale one (or a planted symbolic link) is unlinked, so
    no link is ever followed;
  * fsyncs it, renames it onto the path and fsyncs the directory;
  * removes the temporary on any failure, KeyboardInterrupt and SystemExit included (main()
    turns SIGTERM into SystemExit(143)), so nothing is left under the output's names unless the
    whole file is there."""

import fcntl
import os
import signal
import stat


class OutputRefused(Exception):
    """The output cannot be written without failing or destroying something (exit code 2)."""


def _kind(mode):
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def _check_name(name, is_output, inputs, what, option):
    try:
        st = os.stat(name)
        for inp, ident in inputs:
            if (st.st_dev, st.st_ino) == ident:
                how = "is an input" if inp == name else f"is the same file as {inp}, an input"
                link = "" if inp == name else " (through a link)"
                raise OutputRefused(f"{name}: {how} of this command{link}; write the {what} "
                                    f"elsewhere with {option}")
    except FileNotFoundError:
        pass
    try:
        lst = os.lstat(name)
    except FileNotFoundError:
        return
    if stat.S_ISLNK(lst.st_mode):
        if not is_output:
            return
        try:
            target = os.stat(name)
        except OSError:
            return
        if not stat.S_ISREG(target.st_mode):
            raise OutputRefused(f"{name}: is a link to {_kind(target.st_mode)}, not to a regular "
                                f"file; basin writes its {what} only to regular files")
        return
    if stat.S_ISREG(lst.st_mode):
        return
    if is_output:
        raise OutputRefused(f"{name}: is {_kind(lst.st_mode)}, not a regular file; basin writes "
                            f"its {what} only to regular files (give a file name with {option})")
    raise OutputRefused(f"{name}: is {_kind(lst.st_mode)}; basin needs this name for its own file")


def claim(path, *, overwrite=False, inputs=(), what="output", option="-o"):
    """The checks above and the lock; returns the lock's descriptor (release() gives it up)."""
    if path == "":
        raise OutputRefused(f'{option} "": an empty name names no file; give the {what} a file name')
    if path == "-":
        raise OutputRefused(f"{option} -: give the {what} a file name")
    if path.endswith("/"):
        raise OutputRefused(f"{path}: names a directory; give the {what} a file name")
    ids = []
    for inp in inputs:
        try:
            st = os.stat(inp)
            ids.append((inp, (st.st_dev, st.st_ino)))
        except OSError:
            pass
    parent = os.path.dirname(path) or "."
    if not os.path.isdir(parent):
        raise OutputRefused(f"{path}: the directory {parent} does not exist; create it first, or "
                            f"give another {option}")
    _check_name(path, True, ids, what, option)
    for suffix in (".tmp", ".lock"):
        _check_name(path + suffix, False, ids, what, option)
    lock = path + ".lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputRefused(f"{lock}: another basin process is writing this output (it holds the "
                            "lock); wait for it to finish or write elsewhere") from None
    if os.path.lexists(path) and not overwrite:
        release(path, fd)
        raise OutputRefused(f"{path}: output file exists; pass --overwrite to replace it, or "
                            f"write elsewhere with {option}")
    return fd


def release(path, lock_fd):
    """Gives up the lock of `path` (and removes its file, as the engine's OutputLock does)."""
    try:
        os.unlink(path + ".lock")
    except OSError:
        pass
    os.close(lock_fd)


def write(path, produce, *, overwrite=False, inputs=(), what="output", option="-o", binary=False):
    """Writes the output at `path` by calling produce(fh) on its temporary; returns path."""
    lock = claim(path, overwrite=overwrite, inputs=inputs, what=what, option=option)
    tmp = path + ".tmp"
    ours = False
    try:
        try:
            if stat.S_ISDIR(os.lstat(tmp).st_mode):
                raise OutputRefused(f"{tmp}: is a directory; basin needs this name for its "
                                    "temporary file")
            os.unlink(tmp)  # stale, or a planted link: removed, never followed
        except FileNotFoundError:
            pass
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC,
                     0o666)
        ours = True
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as fh:
            produce(fh)
            fh.flush()
            os.fsync(fh.fileno())
        if os.path.lexists(path):
            st = os.lstat(path)
            if not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
                raise OutputRefused(f"{path}: became {_kind(st.st_mode)} while basin worked")
            if not overwrite:
                raise OutputRefused(f"{path}: a file appeared there while basin worked; not "
                                    "replaced")
        os.rename(tmp, path)
        ours = False
        try:
            dfd = os.open(os.path.dirname(path) or ".", os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
        except OSError:
            pass  # best effort: some filesystems do not sync directories
        return path
    finally:
        if ours:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        release(path, lock)


def write_fd(fd, produce, binary=False):
    """Writes into a descriptor basin opened (the temporary of the output it claimed, or
    stdout): produce(fh), then a flush; basin syncs and renames it."""
    with os.fdopen(fd, "wb" if binary else "w", closefd=False,
                   **({} if binary else {"encoding": "utf-8"})) as fh:
        produce(fh)
        fh.flush()


def exit_on_sigterm():
    """SIGTERM raises SystemExit(143), so that `finally` blocks remove temporaries. SIGXFSZ is
    ignored (Python's default too), so a file-size limit is an OSError (EFBIG) here."""
    def handler(signum, frame):  # noqa: ARG001
        raise SystemExit(128 + signum)
    signal.signal(signal.SIGTERM, handler)


def describe_os_error(e):
    """`e` as a message with the system's reason ("No space left on device")."""
    if isinstance(e, OSError) and e.errno is not None:
        return f"{os.strerror(e.errno)}" + (f" ({e.filename})" if e.filename else "")
    return str(e)


def run_command(prog, run, args, path):
    """Runs run(args), a command-line writer's body, and returns its exit code: a refused output
    is 2, an I/O error 3 naming `path` and the system's reason, any other exception (a bug, a
    file that does not read) 3. SIGTERM raises SystemExit(143) meanwhile (exit_on_sigterm)."""
    import sys

    exit_on_sigterm()
    try:
        return run(args)
    except OutputRefused as e:
        sys.stderr.write(f"{prog}: error: {e}\n")
        return 2
    except OSError as e:
        sys.stderr.write(f"{prog}: error: {path}: {describe_os_error(e)}\n")
        return 3
    except Exception as e:  # noqa: BLE001 - a bug or an unreadable file: exit 3, not 1
        sys.stderr.write(f"{prog}: error: {type(e).__name__}: {e}\n")
        return 3


__all__ = ["OutputRefused", "claim", "release", "write", "write_fd", "exit_on_sigterm",
           "describe_os_error", "run_command"]
