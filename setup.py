"""Package layout for setuptools (the metadata is in pyproject.toml).

The folders keep the project's layout (fmus/, orchestrate/, ssp/); installed, they become the import
packages smsi.fmus, smsi.orchestrate and smsi.ssp, so they cannot clash with other distributions'
top-level names (`orchestrate` is one on PyPI). `smsi` is a namespace package with no folder of its own.
The package list is found here, not written out, so a new sub-package is installed without editing this
file. The bundled scenarios are smsi.ssp's package data (read with importlib.resources).
"""
from setuptools import find_packages, setup

FOLDERS = {"fmus": "smsi.fmus", "orchestrate": "smsi.orchestrate", "ssp": "smsi.ssp"}

packages = [FOLDERS[name.split(".")[0]] + name[len(name.split(".")[0]):]
            for name in find_packages(include=[f"{folder}*" for folder in FOLDERS])]

setup(
    packages=packages,
    package_dir={installed: folder for folder, installed in FOLDERS.items()},
    # C sources of the native FMUs (compiled by the FMU build, shipped in the FMUs)
    package_data={"smsi.fmus": ["*/c/*.c", "*/c/*.h", "c/*.c", "c/*.h"],
                  # the compiled tick loop (orchestrate/compiled_loop.py builds it into the cache);
                  # the Foxglove layout of the live view (smsi run --live; docs/live-view.md)
                  "smsi.orchestrate": ["c/*.c", "c/*.h", "layouts/*.json"],
                  "smsi.ssp": ["*/SystemStructure.ssd", "*/*.ssv"]},
)
