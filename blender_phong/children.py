"""Child processes that end with their parent, and the signals that stop a command.

A command's child (Blender, the bench) runs in a process group of its own, so that whatever
stops the command (Ctrl-C, ``kill``, ``timeout``, a closed terminal) ends the child and
everything it started too, instead of leaving it running as an orphan that writes into the
output folder later: :func:`run` ends the group on any exception (:class:`Stopped` included),
SIGTERM first, then SIGKILL after :data:`GRACE_SECONDS`.

:func:`stop_on_signals` turns SIGINT, SIGTERM and SIGHUP into :class:`Stopped` in the main
thread, so a command leaves by its own clean-up path and reports one line naming the signal
(exit 2: the exit-code contract, docs/bad-input.md).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading

#: The signals that stop a command: Ctrl-C, ``kill`` and ``timeout``, a closed terminal.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: The environment variable naming the file a child process reports into, one line at a time
#: (``exit CODE`` as it ends, and what it has done so far): a child's exit status alone cannot
#: tell a finished run from a program that only exited with the same number.
RESULT_ENV = "PHONG_STUDY_RESULT"

#: Seconds a child group has after SIGTERM before SIGKILL: Blender's own handler ends it at
#: its next Python step, which a long stretch of C code (a shader compilation) may delay.
GRACE_SECONDS = 5.0


class Stopped(Exception):
    """The command was stopped by signal ``signum``; ``detail`` says what that left."""

    def __init__(self, signum, detail=None):
        self.signum = signum
        self.detail = detail
        #: what a child reported (:data:`RESULT_ENV`) before it was ended, if anything
        self.reported = ()
        super().__init__(f"stopped by {signal_name(signum)}" + (f": {detail}" if detail else ""))


def signal_name(signum) -> str:
    """``SIGTERM``, ``SIGINT (Ctrl-C)``, ...: a signal as a user knows it."""
    try:
        name = signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
    return f"{name} (Ctrl-C)" if signum == signal.SIGINT else name


def _raise_stopped(signum, frame):
    raise Stopped(signum)


@contextlib.contextmanager
def stop_on_signals():
    """Inside the block, :data:`STOP_SIGNALS` raise :class:`Stopped` (in the main thread only;
    elsewhere, and for a signal a caller ignores, the block changes nothing). The previous
    handlers come back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {}
    for signum in STOP_SIGNALS:
        previous = signal.getsignal(signum)
        if previous is signal.SIG_IGN:  # nohup, a background job: the caller wants it ignored
            continue
        saved[signum] = previous
        signal.signal(signum, _raise_stopped)
    try:
        yield
    finally:
        for signum, previous in saved.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)


def run(argv, *, env=None, timeout=None, capture=False) -> subprocess.CompletedProcess:
    """``subprocess.run(argv)`` in a process group of its own, which is ended (SIGTERM, then
    SIGKILL) if this process leaves early for any reason: :class:`Stopped`, KeyboardInterrupt,
    ``timeout`` (``subprocess.TimeoutExpired``, as ``subprocess.run`` raises it)."""
    pipe = subprocess.PIPE if capture else None
    # A child started from a worker thread (the bench's Blender workers) stays in its parent's
    # group, so that ending the parent's group (the bench's, by blender-phong) ends it too; and
    # with threads about, code between fork and exec may deadlock, so it goes without
    # _die_with_parent (its thread waits for it anyway).
    main = threading.current_thread() is threading.main_thread()
    alone = threading.active_count() == 1
    proc = subprocess.Popen(argv, env=env, stdout=pipe, stderr=pipe, text=capture or None,
                            process_group=0 if main else None,
                            preexec_fn=_die_with_parent if alone else None)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        end_group(proc, group=main)
        raise
    finally:
        if main:
            _reap_group(proc)
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _die_with_parent():
    """In the child, before exec: SIGKILL when this process dies (Linux's PR_SET_PDEATHSIG),
    so even a SIGKILL of the command, which it cannot pass on, leaves no orphan rendering."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the signals above still end the group


def end_group(proc, grace=GRACE_SECONDS, group=True):
    """End ``proc`` and its process group (``group``; else ``proc`` alone): SIGTERM, then
    SIGKILL after ``grace`` seconds."""
    send = _signal_group if group else (lambda p, signum: p.send_signal(signum))
    # a second Ctrl-C must not interrupt the ending itself
    with _signals_held():
        send(proc, signal.SIGTERM)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            send(proc, signal.SIGKILL)
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
        if proc.stderr is not None:
            proc.stderr.close()


def _reap_group(proc):
    """Whatever of the child's group outlived it (processes Blender started) goes with it."""
    if proc.returncode is not None:
        _signal_group(proc, signal.SIGKILL)


def _signal_group(proc, signum):
    try:
        os.killpg(proc.pid, signum)
    except (ProcessLookupError, PermissionError):
        pass  # the group is gone


@contextlib.contextmanager
def _signals_held():
    """Block :data:`STOP_SIGNALS` in this thread for the block; they arrive afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals go to the main thread anyway
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
