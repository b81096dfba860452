# SPDX-License-Identifier: BSD-3-Clause
"""The ctest python_wheel: usage `wheel_install.py SOURCE WORK`.

Builds an sdist of the source tree SOURCE and a wheel from it (`python -m build --no-isolation`,
so nothing is downloaded), checks the wheel's name and contents, installs it into a fresh venv
WORK/venv made with --system-site-packages (numpy comes from the system), imports cknn there from
outside both trees, checks its version and answers, then uninstalls it with pip. Prints
"python_wheel: skipped: ..." and exits 0 where venv (with ensurepip), build, wheel or setuptools
is missing for this interpreter; exits 1 with the failing step's output otherwise.
"""
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

CHECK = """
import importlib.metadata, sys
import numpy as np
import cknn
assert cknn.__file__.startswith(sys.prefix), f"imported {cknn.__file__}, not the venv's copy"
assert cknn.__version__ == importlib.metadata.version("cknn") == sys.argv[1], cknn.__version__
t = cknn.KDTree("l2", dim=2)
t.insert(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0]]))
d, i = t.query([0.9, 0.2], k=2)
assert i.tolist() == [1, 0] and abs(d[0] - 0.05 ** 0.5) < 1e-12, (d, i)
print(f"{t!r} from {cknn.__file__} answers")
"""

GONE = """
import importlib.util, sys
spec = importlib.util.find_spec("cknn")
print(spec.origin if spec and spec.origin.startswith(sys.prefix) else "")
"""


def skip(why):
    print(f"python_wheel: skipped: {why}")
    sys.exit(0)


def run(step, command, cwd):
    start = time.monotonic()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PYTHONNOUSERSITE"] = "1"
    done = subprocess.run(command, cwd=cwd, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)
    print(f"{step}: {time.monotonic() - start:.1f} s")
    return done


def must(step, command, cwd):
    done = run(step, command, cwd)
    if done.returncode != 0:
        sys.exit(f"python_wheel: {step} failed ({done.returncode}): {' '.join(command)}\n"
                 f"{done.stdout}")
    return done.stdout


def main():
    source, work = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    for module, package in (("build", "python3-build"), ("wheel", "python3-wheel"),
                            ("setuptools", "python3-setuptools"), ("venv", "python3-venv")):
        if importlib.util.find_spec(module) is None:
            skip(f"{sys.executable} has no module {module} (Debian: {package})")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    venv = work / "venv"
    made = run("venv", [sys.executable, "-m", "venv", "--system-site-packages", str(venv)], work)
    if made.returncode != 0:
        skip(f"{sys.executable} -m venv fails (Debian: python3-venv):\n{made.stdout}")

    version = re.search(r"project\(\s*cknn\s+VERSION\s+([0-9.]+)",
                        (source / "CMakeLists.txt").read_text()).group(1)
    dist = work / "dist"
    must("sdist and wheel", [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist),
                             str(source)], work)
    wheels = list(dist.glob("*.whl"))
    if len(wheels) != 1 or not wheels[0].name.startswith(f"cknn-{version}-cp"):
        sys.exit(f"python_wheel: expected one wheel cknn-{version}-cp*, got {os.listdir(dist)}")
    names = zipfile.ZipFile(wheels[0]).namelist()
    for want in ("cknn/__init__.py", "cknn/_cknn.pyi", "cknn/py.typed", "cknn/_cknn.*\\.so"):
        if not any(re.fullmatch(want, n) for n in names):
            sys.exit(f"python_wheel: {wheels[0].name} has no {want}; it holds {names}")

    python = str(venv / "bin" / "python")
    must("install", [python, "-m", "pip", "install", "--no-index", str(wheels[0])], work)
    print(must("import", [python, "-c", CHECK, version], work).strip())
    must("uninstall", [python, "-m", "pip", "uninstall", "-y", "cknn"], work)
    left = must("find after uninstall", [python, "-c", GONE], work).strip()
    if left:
        sys.exit(f"python_wheel: after pip uninstall the venv still has {left}")
    print(f"python_wheel: {wheels[0].name} installs, imports, answers and uninstalls")


if __name__ == "__main__":
    main()
