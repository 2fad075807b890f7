"""``python -m field.precompile [--background PID]``: compile every numba kernel into numba's on-disk cache.

Without options: every kernel, the study's too (the Dockerfile runs this at
build time). ``--background PID``: for process ``PID`` (its parent, in
:func:`field.compile_in_background`), at low priority: first the kernels that
process waits for, then a line saying so (:data:`field.compiled.READY_LINE`),
then the study's; it stops as soon as that process is gone.
"""

from __future__ import annotations

import os
import sys
import threading

from field.compiled import READY_LINE, compile_kernels, exit_with_parent


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not (argv == [] or (len(argv) == 2 and argv[0] == "--background" and argv[1].isdigit())):
        print("usage: python -m field.precompile [--background PID]", file=sys.stderr)
        return 2
    if argv:
        if hasattr(os, "nice"):
            os.nice(10)  # the process that asked for it is serving: let it have the CPU first
        # The parent's pid comes from the parent: one that died before this line is noticed too.
        threading.Thread(target=exit_with_parent, args=(int(argv[1]),), daemon=True).start()
    if argv:
        compile_kernels(study=False)
        print(READY_LINE, flush=True)
        compile_kernels(interactive=False)
    else:
        compile_kernels()
    return 0


if __name__ == "__main__":
    sys.exit(main())
