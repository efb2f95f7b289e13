"""Build the C-source plant FMU ``plant_c`` (FMI 2.0 co-simulation).

A drop-in for the Python plant FMU: the same interface (fmus/plant/interface.py: names, value references,
types, units, start values, dependencies), the same numbers, much faster. The C sources live in
``fmus/plant/c/`` (config.h, model.c; the FMI 2 layer, linalg and pyrepr are shared, in ``fmus/c/``);
fmus/c_fmu.py generates ``vr.h`` (included by ``config.h``: value references, the
Formulation enumeration, start values from fmus/plant/params.py DEFAULTS), ``guid.h`` and
``modelDescription.xml`` from the declaration, compiles ``binaries/linux64/plant_c.so`` and zips it all.

Usage: ``python -m smsi.fmus.plant.build_c [OUT.fmu] [--source-only]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from smsi.fmus.c_fmu import NATIVE_PARTS, build_native

MODEL_IDENTIFIER = "plant_c"
_NATIVE = NATIVE_PARTS[MODEL_IDENTIFIER]   # the one list of its files (fmus/c_fmu.py)
C_DIR = _NATIVE.c_dir
C_SOURCES = _NATIVE.sources                # compiled, listed in <SourceFiles> (with the shared units')
C_HEADERS = _NATIVE.headers                # shipped; vr.h and guid.h are generated
SHARED = _NATIVE.shared                    # fmus/c: the FMI 2 layer, LU + expm for the exact ZOH, pyrepr


def build_plant_c(out_path: Path, with_binary: bool = True) -> Path:
    """Build plant_c.fmu at ``out_path`` (a ``.fmu`` file, or a directory to put ``plant_c.fmu`` in).

    Always ships ``sources/`` (listed in <SourceFiles>, rebuildable with ``fmpy compile``); with
    ``with_binary`` also ``binaries/linux64/plant_c.so``.  Returns the path of the FMU.
    """
    return build_native(MODEL_IDENTIFIER, out_path, with_binary=with_binary)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=f"{MODEL_IDENTIFIER}.fmu", type=Path)
    ap.add_argument("--source-only", action="store_true", help="do not compile the linux64 binary")
    a = ap.parse_args(argv)
    print(build_plant_c(a.out, with_binary=not a.source_only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
