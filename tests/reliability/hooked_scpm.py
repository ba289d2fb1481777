"""``python hooked_scpm.py HOOK ARGS...``: ``scpm ARGS`` that stops at a chosen moment, for
the interrupt tests to send it a signal there.

At the moment it prints ``HOOK <name>`` on stderr and waits (a signal ends the wait):

* ``simulate``: before the simulation runs;
* ``write``: mid-write, the first file of the set written under its temporary name,
  before it is renamed;
* ``swap``: at the renames that put the set in place, where interrupts are held (it
  waits 2 s, then lets the renames go on);
* ``chunk``: after a sweep's first chunk file is written;
* ``block``: a run streamed to its files in blocks of 4096 samples, at its second block
  (the first block's CSV rows on disk under the set's temporary name).
"""

from __future__ import annotations

import os
import sys
import time


def _pause(name: str, seconds: float = 120.0) -> None:
    print(f"HOOK {name}", file=sys.stderr, flush=True)
    time.sleep(seconds)


def install(hook: str) -> None:
    import scpm._files
    import scpm.io.results
    import scpm.io.sweep_output
    import scpm.pipeline

    if hook == "simulate":
        stream_scenario = scpm.pipeline.stream_scenario  # what the simulate command runs

        def paused(*args, **kwargs):
            _pause("simulate")
            return stream_scenario(*args, **kwargs)

        scpm.pipeline.stream_scenario = paused
    elif hook == "write":
        replace = os.replace

        def paused_replace(src, dst, *args, **kwargs):
            # a file of the result set: its temporary folder is .OUT.PID.tmp (not the program cache's files)
            in_set = os.path.basename(os.path.dirname(os.fspath(dst))).endswith(".tmp")
            if in_set and not getattr(paused_replace, "done", False):
                paused_replace.done = True  # type: ignore[attr-defined]
                _pause("write")
            return replace(src, dst, *args, **kwargs)

        os.replace = paused_replace
    elif hook == "swap":
        replace_folder = scpm._files.replace_folder

        def paused_swap(new, folder):
            _pause("swap", 2.0)
            return replace_folder(new, folder)

        scpm._files.replace_folder = paused_swap
    elif hook == "chunk":
        write_chunk = scpm.io.sweep_output.write_chunk

        def paused_chunk(*args, **kwargs):
            write_chunk(*args, **kwargs)
            _pause("chunk")

        scpm.io.sweep_output.write_chunk = paused_chunk
    elif hook == "block":
        sys.modules["scpm.sc.simulate"].BLOCK = 4096  # type: ignore[attr-defined]
        write_block = scpm.io.results.TrajectoryWriter.__call__

        def paused_block(writer, first, total, arrays):
            if first:
                _pause("block")
            return write_block(writer, first, total, arrays)

        scpm.io.results.TrajectoryWriter.__call__ = paused_block  # type: ignore[method-assign]
    else:
        raise SystemExit(f"unknown hook {hook!r}")


if __name__ == "__main__":
    install(sys.argv[1])
    import runpy

    # python -m scpm ARGS, with its way out (an interrupted command's included)
    sys.argv[1:] = sys.argv[2:]
    runpy.run_module("scpm", run_name="__main__", alter_sys=True)
