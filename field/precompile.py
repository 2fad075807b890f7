"""``python -m field.precompile [--background]``: compile every numba kernel into numba's on-disk cache.

Without options: every kernel, the study's too (the Dockerfile runs this at
build time). ``--background``: the kernels :func:`field.compile_in_background`
waits for, at low priority, ending with the process that started it.
"""

from __future__ import annotations

import os
import sys
import threading

from field.compiled import compile_kernels, exit_with_parent


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv not in ([], ["--background"]):
        print("usage: python -m field.precompile [--background]", file=sys.stderr)
        return 2
    background = argv == ["--background"]
    if background:
        if hasattr(os, "nice"):
            os.nice(10)  # the process that asked for it is serving: let it have the CPU first
        threading.Thread(target=exit_with_parent, args=(os.getppid(),), daemon=True).start()
    compile_kernels(study=not background)
    return 0


if __name__ == "__main__":
    sys.exit(main())
