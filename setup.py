# SPDX-License-Identifier: BSD-3-Clause
"""setuptools build of the Python package cknn (metadata in pyproject.toml).

The extension cknn._cknn is built by the project's own CMake: build_ext configures the root
CMakeLists.txt with only the Python module enabled (Release, for the interpreter running this
build), builds the target cknn_python and copies the result to where setuptools packs it. The
package version is the one in the root CMakeLists.txt's project() call. Nothing is downloaded:
the build needs cmake, a C++20 compiler, Eigen 3.4 and pybind11 installed (Debian:
cmake g++ libeigen3-dev pybind11-dev).
"""
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def cmake_project_version():
    """The VERSION of project(cknn ...) in the root CMakeLists.txt."""
    text = (ROOT / "CMakeLists.txt").read_text()
    found = re.search(r"project\(\s*cknn\s+VERSION\s+([0-9][0-9.]*)", text)
    if not found:
        sys.exit("setup.py: no project(cknn VERSION ...) in CMakeLists.txt")
    return found.group(1)


class cmake_build_ext(build_ext):
    """Builds each extension (only cknn._cknn) with CMake instead of setuptools' compiler."""

    def build_extension(self, ext):
        build = Path(self.build_temp).resolve() / "cmake"
        configure = [
            "cmake", "-S", str(ROOT), "-B", str(build),
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DPython_EXECUTABLE={sys.executable}",
            "-DCKNN_BUILD_PYTHON=ON",
            "-DCKNN_BUILD_TESTS=OFF",
            "-DCKNN_BUILD_EXAMPLES=OFF",
            "-DCKNN_BUILD_BENCH=OFF",
            "-DCKNN_BUILD_PLANNER=OFF",
        ]
        compile_ = ["cmake", "--build", str(build), "--target", "cknn_python"]
        if self.parallel:
            compile_ += ["--parallel", str(self.parallel)]
        for command in (configure, compile_):
            print(" ".join(command), flush=True)
            subprocess.run(command, check=True)
        built = build / "python" / "cknn" / ("_cknn" + sysconfig.get_config_var("EXT_SUFFIX"))
        if not built.exists():
            sys.exit(f"setup.py: CMake built no {built} (was pybind11 found? Debian: pybind11-dev)")
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, target)


setup(
    version=cmake_project_version(),
    packages=["cknn"],
    package_dir={"cknn": "python/cknn"},
    package_data={"cknn": ["py.typed", "*.pyi"]},
    ext_modules=[Extension("cknn._cknn", sources=[])],
    cmdclass={"build_ext": cmake_build_ext},
    zip_safe=False,
)
