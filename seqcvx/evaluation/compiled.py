"""Generated C for the CasADi engine's functions: compiled once per expression, in the background, cached on disk.

CasADi's virtual machine evaluates an expression about ten times slower than the same expression generated
as C and compiled (the car's flow and Jacobians at N = 100: 2.3 ms against 0.23 ms; the robot arm's Hessians
15.5 ms against 1.0 ms).  Each one-interval function of :class:`~seqcvx.evaluation.casadi_flow.CasadiEngine`
is therefore generated as C (``casadi.CodeGenerator``) and compiled with the system's C compiler at ``-O1``
into a shared library named after the function (a hash of the traced expressions it is made of), the CasADi
version and the compiler's flags, in a cache folder: a later process (or solve) with the same dynamics and
substeps loads it in under a millisecond.  The compiling runs in a background thread, at a lower priority,
while the virtual machine evaluates (a first solve waits for nothing); the evaluations switch to the library
once it is there.

Functions beyond :data:`COMPILE_LIMIT` instructions are left to the virtual machine (and their flows to
numpy); several processes wanting the same library (a sweep's workers) compile it once, behind a lock file.
The cache folder is ``$SEQCVX_CACHE_DIR``, else ``$XDG_CACHE_HOME/seqcvx``, else ``~/.cache/seqcvx``.  No
compiler (``$CC``, else ``cc``, ``gcc`` or ``clang`` on the ``PATH``), a folder that cannot be written or
``SEQCVX_COMPILE=0`` leave the virtual machine in use; a library already in the cache is loaded all the same.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["CompiledFunction", "cache_folder", "compiler", "expression_digest", "library_path", "FLAGS",
           "COMPILE_LIMIT", "LOCK_AGE"]

#: The compiler's flags (part of every library's hash).
FLAGS = ("-O1", "-shared", "-fPIC")
#: Functions of more instructions are not compiled: gcc took minutes and 2 GB on a 40-state chain's flow (485
#: thousand instructions; its Hessian has 1.3 million), against 1-7 s for the test set's (4 to 25 thousand).
COMPILE_LIMIT = 400_000
#: A compiling started by another process is waited for while its lock file is younger than this [s].
LOCK_AGE = 600.0
#: Environment variables: where the libraries go, and whether to compile new ones ("0": no).
CACHE_VARIABLE, COMPILE_VARIABLE = "SEQCVX_CACHE_DIR", "SEQCVX_COMPILE"


#: The code the compiler's shell runs in another Python: ``argv[1]`` a saved CasADi function, ``argv[2]`` the C file.
_GENERATE = ("import os, sys, casadi; f = casadi.Function.load(sys.argv[1]); "
             "g = casadi.CodeGenerator(os.path.basename(sys.argv[2]), {'with_header': False}); g.add(f); "
             "g.generate(os.path.dirname(sys.argv[2]) + os.sep)")
#: The functions whose compiling was started in this process (see :func:`_launch_before_exit`).
_PENDING: list[CompiledFunction] = []


@atexit.register
def _launch_before_exit() -> None:
    """At the interpreter's exit, wait (a few seconds at most) for the compilings started here to have handed
    their C to the compiler's own shell, which outlives the process: a script that ends a moment after its
    first solve still leaves the libraries for the next one."""
    for function in _PENDING:
        function._launched.wait(timeout=5.0)


def cache_folder() -> Path:
    """The folder of the compiled libraries (see the module docstring).

    Returns
    -------
    pathlib.Path
    """
    given = os.environ.get(CACHE_VARIABLE)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "seqcvx"


def compiler() -> str | None:
    """The C compiler to use: ``$CC``, else the first of ``cc``, ``gcc``, ``clang`` on the ``PATH``; None if
    there is none or ``SEQCVX_COMPILE=0``.

    Returns
    -------
    str or None
    """
    if os.environ.get(COMPILE_VARIABLE, "1").strip() == "0":
        return None
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        found = shutil.which(name)
        if found:
            return found
    return None


def library_path(name: str) -> Path:
    """Where the compiled library of the function ``name`` lies in the cache: its name (unique to its
    expression), then a hash of the CasADi version and the compiler's flags.

    Parameters
    ----------
    name : str
        The function's name.

    Returns
    -------
    pathlib.Path
    """
    import casadi

    build = hashlib.sha256(" ".join((casadi.__version__, *FLAGS)).encode()).hexdigest()[:8]
    return cache_folder() / f"{name}_{build}.so"


def expression_digest(*functions: Any, extra: str = "") -> str:
    """A short hash of CasADi functions' serialised forms and ``extra``: what names a generated function.

    Parameters
    ----------
    *functions : casadi.Function
        The functions the generated one is made of (the traced dynamics, say).
    extra : str
        Whatever else it depends on (the substeps, say).

    Returns
    -------
    str
        20 hexadecimal digits.
    """
    text = "\n".join([*(function.serialize() for function in functions), extra])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class CompiledFunction:
    """A CasADi function evaluated by its compiled library once that exists, by the virtual machine until then.

    A library already in the cache is loaded without building the function's expression at all (a fresh process
    solving a problem solved before skips CasADi's differentiation); otherwise the function is built, evaluated
    by the virtual machine and compiled in the background.

    Parameters
    ----------
    name : str
        The function's name, unique to its expression (the library's file is named after it, with the CasADi
        version and the compiler's flags).
    build : callable
        ``build() -> casadi.Function``: the ``SX`` function of one interval named ``name``.

    Attributes
    ----------
    compiled : bool
        Whether :meth:`current` is the compiled library.
    compilable : bool
        Whether it is small enough to compile (:data:`COMPILE_LIMIT`; True for a library found in the cache).
    error : str or None
        Why compiling failed (None when it did not, or has not finished).
    """

    def __init__(self, name: str, build: Callable[[], Any]) -> None:
        import casadi

        self._casadi = casadi
        self._name = name
        self._path = library_path(name)
        self._build = build
        self._function: Any = None
        self._loaded: Any = None
        self._thread: threading.Thread | None = None
        self._launched = threading.Event()  # the compiler's shell is running (or there is nothing to launch)
        self._locked = False  # this process holds the library's lock file
        self.error: str | None = None
        self.compilable = True
        if self._load():
            return
        self._function = build()
        self.compilable = self._function.n_instructions() <= COMPILE_LIMIT
        command = compiler() if self.compilable else None
        if command is not None:
            self._thread = threading.Thread(target=self._compile, args=(command,), daemon=True,
                                            name=f"seqcvx-compile-{self._name}")
            _PENDING.append(self)
            self._thread.start()

    @property
    def compiled(self) -> bool:
        """Whether :meth:`current` is the compiled library."""
        return self._loaded is not None

    def current(self) -> Any:
        """The compiled function if its library is ready (loaded now if it has just been made), else the
        virtual machine's.

        Returns
        -------
        casadi.Function
        """
        if self._loaded is None and self._thread is not None and not self._thread.is_alive():
            self._thread = None
            self._load()
        return self._function if self._loaded is None else self._loaded

    def expression(self) -> Any:
        """The function's ``SX`` form (built now if its library was loaded without it).

        Returns
        -------
        casadi.Function
        """
        if self._function is None:
            self._function = self._build()
        return self._function

    def wait(self) -> bool:
        """Wait for a compiling in progress to end; True if the compiled function is then in use.

        Returns
        -------
        bool
        """
        if self._thread is not None:
            self._thread.join()
        self.current()
        return self.compiled

    def _load(self) -> bool:
        if not self._path.is_file():
            return False
        try:
            self._loaded = self._casadi.external(self._name, str(self._path))
        except RuntimeError as exc:  # a damaged file: compiled anew
            self.error = f"could not load {self._path}: {exc}"
            return False
        return True

    def _compile(self, command: str) -> None:
        """Generate the C source and compile it into the cache, unless another process is compiling it (its lock
        file is there and fresh): then wait for its library.

        The compiler runs in a shell of its own session, which moves the library into place (whole or not at
        all), removes the build folder and then the lock: a process that ends before the compiler does (a short
        script's first solve) still leaves the library for the next one."""
        lock = self._path.with_suffix(".lock")
        try:
            folder = self._path.parent
            folder.mkdir(parents=True, exist_ok=True)
            if not self._lock(lock):
                self._launched.set()  # (another process's compiler is at work: nothing to hand over at exit)
                while lock.exists() and time.time() - lock.stat().st_mtime < LOCK_AGE and not self._path.is_file():
                    time.sleep(0.2)
                return
            build = Path(tempfile.mkdtemp(dir=folder, prefix=".build-"))
            source = build / f"{self._name}.c"
            serialised = build / f"{self._name}.casadi"
            self.expression().save(str(serialised))
            library = build / self._path.name
            lowered = [nice, "-n", "10"] if (nice := shutil.which("nice")) else []  # after the solve's own work
            # The C is generated by another Python (CasADi's code generation holds this one's GIL) and compiled, in
            # a shell of its own session.
            generate = shlex.join([*lowered, sys.executable, "-c", _GENERATE, str(serialised), str(source)])
            compile_command = shlex.join([*lowered, command, *FLAGS, str(source), "-o", str(library)])
            errors = shlex.quote(str(build / "errors.txt"))
            script = (f"{generate} 2> {errors} && {compile_command} 2>> {errors} && "
                      f"mv -f {shlex.quote(str(library))} {shlex.quote(str(self._path))}; status=$?; "
                      f"[ $status -eq 0 ] && rm -rf {shlex.quote(str(build))}; rm -f {shlex.quote(str(lock))}; "
                      f"exit $status")  # (the lock last: once it is gone, so is everything the compiling left)
            shell = subprocess.Popen(["sh", "-c", script], start_new_session=True, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
            self._locked = False  # the shell removes the lock now
            self._launched.set()
            returncode = shell.wait(timeout=3600)
            if returncode:
                errors = build / "errors.txt"
                text = errors.read_text(errors="replace")[:500] if errors.is_file() else ""
                self.error = f"{command} exited with {returncode}: {text}"
        except (OSError, subprocess.SubprocessError) as exc:
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._launched.set()
            if self._locked:
                lock.unlink(missing_ok=True)

    def _lock(self, lock: Path) -> bool:
        """Take the lock file ``lock`` (True), or find it held by a compiling under way elsewhere (False); a lock
        older than :data:`LOCK_AGE` is stale (its process ended mid-way) and taken over."""
        for _ in range(2):
            try:
                os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                self._locked = True
                return True
            except FileExistsError:
                try:
                    if time.time() - lock.stat().st_mtime < LOCK_AGE:
                        return False
                    lock.unlink(missing_ok=True)
                except FileNotFoundError:
                    continue
        return False
