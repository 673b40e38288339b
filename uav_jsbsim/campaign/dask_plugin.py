"""Dask worker plugin (imported only with ``distributed`` installed)."""

from __future__ import annotations

import signal

from distributed.diagnostics.plugin import WorkerPlugin


class IgnoreSigint(WorkerPlugin):
    """Ctrl-C in the terminal reaches every process of the group; on a LocalCluster the campaign (the
    parent) stops the workers itself, so they ignore it instead of printing a traceback each."""

    idempotent = True
    name = "uav-jsbsim-ignore-sigint"

    def setup(self, worker) -> None:  # runs in the worker's main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)
