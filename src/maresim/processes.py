"""Worker processes that leave with the process that started them (a sweep's workers, the figure worker)."""

from __future__ import annotations

import os
import signal
import sys

#: prctl's option that sends a signal to this process when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def worker_start(parent: int) -> None:
    """In a worker process: die on SIGTERM (a fork inherits the CLI's handler), leave Ctrl-C to the main
    process, and die with the main process even when it is SIGKILLed: an orphaned worker would idle
    forever, holding the pipes and the folder's lock it inherited."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # the main process died before the death signal was set
        os._exit(1)


__all__ = ["worker_start"]
