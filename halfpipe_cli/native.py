"""Building, caching and loading the native (C) modules with cffi.

A module is described by a :class:`ModuleSpec` (its C sources and cffi declarations).
It is compiled with cffi's out-of-line API mode into a user cache directory
(``$HALFPIPE_CACHE_DIR``, else ``$XDG_CACHE_HOME/halfpipe``, else ``~/.cache/halfpipe``),
keyed by a hash of the sources, the compiler, the flags, cffi and the Python ABI:

* it is built once, in a private temporary directory under a file lock, and moved into
  place atomically, so that processes starting together on a cold cache all succeed;
* each built module records the sha256 of its shared object; a truncated or altered
  file fails that check and is rebuilt;
* a cache directory that cannot be written falls back to a private temporary one, with
  a warning;
* with no C compiler, :class:`~halfpipe_cli.errors.NativeError` says what to install.

Nothing is compiled at import time: :func:`load_model` builds on first use.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib.util
import json
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import ModuleType

import numpy as np

from halfpipe_cli.errors import InputError, NativeError

#: Flags for every native module. ISO C99 keeps floating-point contraction off; never
#: ``-ffast-math``.
COMPILE_FLAGS = ("-O2", "-std=c99", "-fno-fast-math", "-Wall")
CDEF_BEGIN, CDEF_END = "/* BEGIN CDEF */", "/* END CDEF */"
MODEL_HEADER = "halfpipe_model.h"


def generated_dir() -> Path:
    """Directory of the emitted C sources: the installed package data or the repository's."""
    packaged = Path(str(resources.files("halfpipe_cli"))) / "_generated"
    if (packaged / MODEL_HEADER).is_file():
        return packaged
    repository = Path(__file__).resolve().parent.parent / "generated"
    if (repository / MODEL_HEADER).is_file():
        return repository
    raise NativeError("the generated C sources are missing: run `make generated`, or "
                      "reinstall halfpipe")


def csrc_dir() -> Path:
    """Directory of the hand-written C sources (integrator, ride driver)."""
    return Path(__file__).resolve().parent / "csrc"


# --- cache location -------------------------------------------------------------------


@functools.cache
def cache_dir() -> Path:
    """The writable cache directory (created on demand; may fall back to a private one)."""
    configured = os.environ.get("HALFPIPE_CACHE_DIR")
    if configured:
        root = Path(configured)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = Path(base) / "halfpipe"
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=root, prefix=".probe-", delete=True)
        probe.close()
        return root
    except OSError as exc:
        private = Path(tempfile.mkdtemp(prefix="halfpipe-cache-"))
        warnings.warn(
            f"cache directory {root} is not writable ({exc.strerror or exc}); "
            f"using a private temporary cache {private} for this run",
            RuntimeWarning,
            stacklevel=2,
        )
        return private


# --- compiler -------------------------------------------------------------------------


@functools.cache
def compiler_command() -> list[str]:
    """The C compiler command that cffi/setuptools will use."""
    configured = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    return shlex.split(configured)


@functools.cache
def compiler_identity() -> str:
    """First line of ``CC --version``; raises NativeError if there is no compiler."""
    command = compiler_command()
    executable = shutil.which(command[0])
    if executable is None:
        raise NativeError(
            f"no C compiler found (looked for {command[0]!r}): halfpipe compiles its model "
            "with cffi and needs one. Install gcc (Debian/Ubuntu: `apt-get install gcc`), "
            "or set CC to a working compiler."
        )
    try:
        result = subprocess.run([executable, "--version"], capture_output=True, text=True,
                                timeout=30, check=False)
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeError(f"the C compiler {executable} does not run: {exc}") from exc
    first = (result.stdout or result.stderr).strip().splitlines()
    return f"{' '.join(command)} :: {first[0] if first else 'unknown'}"


# --- module specification -------------------------------------------------------------


@dataclass(frozen=True)
class ModuleSpec:
    """The C sources of one native module.

    Attributes
    ----------
    name
        Short logical name (``model``, ``expr``...); part of the module's file name.
    files
        ``(file name, text)`` of every source and header; all ``.c`` files are compiled.
    cdef
        Declarations for cffi.
    prelude
        The C text of cffi's wrapper module (typically ``#include`` lines).
    """

    name: str
    files: tuple[tuple[str, str], ...]
    cdef: str
    prelude: str
    flags: tuple[str, ...] = COMPILE_FLAGS

    @functools.cached_property
    def key(self) -> str:
        import cffi

        digest = hashlib.sha256()
        for part in (self.name, self.cdef, self.prelude, " ".join(self.flags),
                     compiler_identity(), cffi.__version__, sys.implementation.cache_tag,
                     sysconfig.get_config_var("EXT_SUFFIX") or "", sys.platform):
            digest.update(part.encode() + b"\0")
        for file_name, text in sorted(self.files):
            digest.update(file_name.encode() + b"\0" + text.encode() + b"\0")
        return digest.hexdigest()

    @property
    def module_name(self) -> str:
        return f"_halfpipe_{self.name}_{self.key[:20]}"


def extract_cdef(header_text: str) -> str:
    """The declarations between ``/* BEGIN CDEF */`` and ``/* END CDEF */`` of a header."""
    try:
        start = header_text.index(CDEF_BEGIN) + len(CDEF_BEGIN)
        end = header_text.index(CDEF_END, start)
    except ValueError as exc:
        raise NativeError("a C header lacks its CDEF markers") from exc
    return header_text[start:end]


def model_spec(source_dir: Path | None = None, extra_dirs: Sequence[Path] = ()) -> ModuleSpec:
    """The spec of the main module: everything in ``generated/`` (and ``extra_dirs``)."""
    directories = [source_dir or generated_dir(), *extra_dirs]
    files: list[tuple[str, str]] = []
    cdef_parts: list[str] = []
    includes: list[str] = []
    for directory in directories:
        for path in sorted(directory.iterdir()):
            if path.suffix in (".c", ".h") and not path.name.startswith("."):
                files.append((path.name, path.read_text()))
                if path.suffix == ".h":
                    text = path.read_text()
                    if CDEF_BEGIN in text:
                        cdef_parts.append(extract_cdef(text))
                        includes.append(f'#include "{path.name}"')
    names = [name for name, _ in files]
    if len(set(names)) != len(names):
        raise NativeError("two native source files share a name")
    return ModuleSpec("model", tuple(files), "\n".join(cdef_parts), "\n".join(includes))


# --- building -------------------------------------------------------------------------


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    with open(path, "a+b") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


@contextlib.contextmanager
def _redirect_output(log_path: Path) -> Iterator[None]:
    """Send this process's stdout/stderr (file descriptors 1 and 2) to ``log_path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(log_path, "ab") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _module_file(directory: Path, spec: ModuleSpec) -> Path:
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return directory / f"{spec.module_name}{suffix}"


def _is_valid(directory: Path, spec: ModuleSpec) -> bool:
    module_file = _module_file(directory, spec)
    record = directory / "module.sha256"
    try:
        return record.read_text().strip() == _sha256_file(module_file)
    except OSError:
        return False


def _compile(spec: ModuleSpec, build_root: Path) -> Path:
    import cffi

    source_dir = build_root / "src"
    source_dir.mkdir()
    for file_name, text in spec.files:
        (source_dir / file_name).write_text(text)
    ffi = cffi.FFI()
    ffi.cdef(spec.cdef)
    ffi.set_source(
        spec.module_name,
        spec.prelude,
        sources=[str(source_dir / n) for n, _ in sorted(spec.files) if n.endswith(".c")],
        include_dirs=[str(source_dir)],
        extra_compile_args=list(spec.flags),
        libraries=["m"],
    )
    log_path = build_root / "build.log"
    try:
        with _redirect_output(log_path), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            built = ffi.compile(tmpdir=str(build_root / "build"), verbose=False)
    except Exception as exc:  # noqa: BLE001 - any build failure becomes one clear message
        log = log_path.read_text(errors="replace") if log_path.exists() else ""
        tail = "\n".join(log.strip().splitlines()[-25:])
        raise NativeError(f"compiling the native module {spec.name!r} failed: {exc}\n{tail}"
                          ) from exc
    return Path(built)


def build(spec: ModuleSpec) -> Path:
    """Return the directory of a valid built module for ``spec``, building it if needed."""
    root = cache_dir()
    target = root / spec.key[:32]
    if _is_valid(target, spec):
        return target
    with _file_lock(root / f"{spec.key[:32]}.lock"):
        if _is_valid(target, spec):  # another process built it while we waited
            return target
        if target.exists():  # truncated, tampered or half-removed: start afresh
            trash = root / f".trash-{spec.key[:12]}-{os.getpid()}"
            os.replace(target, trash)
            shutil.rmtree(trash, ignore_errors=True)
        build_root = Path(tempfile.mkdtemp(prefix=f".build-{spec.key[:12]}-", dir=root))
        try:
            built = _compile(spec, build_root)
            final = build_root / "final"
            final.mkdir()
            module_file = _module_file(final, spec)
            shutil.move(str(built), module_file)
            (final / "module.sha256").write_text(_sha256_file(module_file) + "\n")
            (final / "sources.json").write_text(json.dumps(
                {"name": spec.name, "files": [n for n, _ in spec.files],
                 "flags": list(spec.flags), "compiler": compiler_identity()}, indent=1))
            os.replace(final, target)
            with open(root / "builds.log", "a") as log:  # one line per compilation
                log.write(f"{spec.key[:32]} {spec.name} pid={os.getpid()}\n")
        finally:
            shutil.rmtree(build_root, ignore_errors=True)
    return target


_LOADED: dict[str, ModuleType] = {}


def load(spec: ModuleSpec) -> ModuleType:
    """Build (if needed) and import the module of ``spec``; return it (``.ffi``, ``.lib``)."""
    if spec.key in _LOADED:
        return _LOADED[spec.key]
    directory = build(spec)
    module_file = _module_file(directory, spec)
    import_spec = importlib.util.spec_from_file_location(spec.module_name, module_file)
    if import_spec is None or import_spec.loader is None:  # pragma: no cover
        raise NativeError(f"cannot load {module_file}")
    module = importlib.util.module_from_spec(import_spec)
    try:
        import_spec.loader.exec_module(module)
    except ImportError as exc:
        raise NativeError(f"loading the native module {module_file} failed: {exc}") from exc
    _LOADED[spec.key] = module
    return module


# --- calling emitted functions --------------------------------------------------------


@dataclass(frozen=True)
class NativeFunction:
    """One emitted function: ``hp_NAME`` and ``hp_NAME_batch`` with named ports."""

    name: str
    inputs: tuple[str, ...]
    params: tuple[str, ...]
    outputs: tuple[str, ...]
    module: ModuleType = field(repr=False)

    @property
    def pointer(self):
        """The C function pointer of the single-point form (for use by other C code)."""
        return self.module.ffi.addressof(self.module.lib, f"hp_{self.name}")

    def __call__(self, inputs: np.ndarray | Sequence[float],
                 params: np.ndarray | Sequence[float] = ()) -> np.ndarray:
        """Evaluate at one point (shape ``(nin,)``) or at many (``(n, nin)``)."""
        values = np.ascontiguousarray(inputs, dtype=np.float64)
        parameters = np.ascontiguousarray(params, dtype=np.float64)
        if parameters.shape != (len(self.params),):
            raise InputError(f"{self.name}: expected {len(self.params)} parameters "
                             f"{self.params}, got shape {parameters.shape}")
        if values.shape[-1:] != (len(self.inputs),) or values.ndim not in (1, 2):
            raise InputError(f"{self.name}: expected inputs of shape (n, {len(self.inputs)}) "
                             f"or ({len(self.inputs)},), got {values.shape}")
        ffi, lib = self.module.ffi, self.module.lib
        par = ffi.from_buffer("double[]", parameters) if parameters.size else ffi.NULL
        if values.ndim == 1:
            out = np.empty(len(self.outputs))
            getattr(lib, f"hp_{self.name}")(ffi.from_buffer("double[]", values), par,
                                            ffi.from_buffer("double[]", out))
            return out
        out = np.empty((values.shape[0], len(self.outputs)))
        getattr(lib, f"hp_{self.name}_batch")(values.shape[0], ffi.from_buffer("double[]", values),
                                              par, ffi.from_buffer("double[]", out))
        return out


@dataclass(frozen=True)
class NativeModel:
    """The loaded main module and its manifest of emitted functions."""

    module: ModuleType = field(repr=False)
    manifest: dict

    @property
    def ffi(self):
        return self.module.ffi

    @property
    def lib(self):
        return self.module.lib

    def function(self, name: str) -> NativeFunction:
        """The emitted function ``hp_NAME`` with its port names."""
        try:
            entry = self.manifest["functions"][name]
        except KeyError:
            raise NativeError(f"the native model has no function {name!r}") from None
        return NativeFunction(name, tuple(entry["inputs"]), tuple(entry["params"]),
                              tuple(entry["outputs"]), self.module)


def module_manifest(module: ModuleType) -> dict:
    """The JSON manifest compiled into ``module`` by codegen."""
    return json.loads(module.ffi.string(module.lib.hp_manifest()).decode())


@functools.cache
def load_model(source_dir: Path | None = None) -> NativeModel:
    """Build (once, cached) and load the main native module.

    ``source_dir`` holds the emitted C (default: :func:`generated_dir`).
    """
    module = load(model_spec(source_dir, extra_dirs=_csrc_dirs()))
    return NativeModel(module, module_manifest(module))


def _csrc_dirs() -> list[Path]:
    directory = csrc_dir()
    return [directory] if directory.is_dir() and any(directory.glob("*.c")) else []


# --- modules for user expressions -----------------------------------------------------


def _codegen_stamp() -> str:
    import codegen  # the package __init__ only: no SymPy

    return codegen.source_stamp()


def user_function(kind: str, key: str, build_functions) -> NativeFunction:
    """Compile (once, cached) the functions of a user expression; return the first.

    Parameters
    ----------
    kind
        What the expression is for (``pump``, ``curve``): part of the names.
    key
        The expression's canonical key (:attr:`halfpipe_cli.expr.Expression.key`).
    build_functions
        ``build_functions(name) -> list[codegen.emit.CFunction]``, called only when the
        C text is not cached yet (it imports SymPy), with the function name to use.
    """
    name = f"{kind}_{key[:16]}"
    module = f"hp_user_{name}"
    text_cache = cache_dir() / "sources" / f"{module}-{_codegen_stamp()[:16]}.json"
    cached = _read_text_cache(text_cache, module, name)
    if cached is None:
        from codegen.emit import standalone_files

        functions = build_functions(name)
        cached = {
            "files": standalone_files(module, functions),
            "functions": {f.name: {"inputs": [p.name for p in f.inputs],
                                   "params": [p.name for p in f.params],
                                   "outputs": [p.name for p in f.outputs]}
                          for f in functions},
        }
        cached["sha256"] = _text_digest(cached)
        text_cache.parent.mkdir(parents=True, exist_ok=True)
        temporary = text_cache.with_name(f".{text_cache.name}.{os.getpid()}.tmp")
        temporary.write_text(json.dumps(cached, sort_keys=True))
        os.replace(temporary, text_cache)
    files = cached["files"]
    spec = ModuleSpec(name, tuple(sorted(files.items())), extract_cdef(files[f"{module}.h"]),
                      f'#include "{module}.h"')
    loaded = load(spec)
    entry = cached["functions"][name]
    return NativeFunction(name, tuple(entry["inputs"]), tuple(entry["params"]),
                          tuple(entry["outputs"]), loaded)


def _text_digest(cached: dict) -> str:
    body = {"files": cached["files"], "functions": cached["functions"]}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _read_text_cache(path: Path, module: str, name: str) -> dict | None:
    """The cached C text of a user expression, or None if missing, damaged or altered
    (then it is emitted again): the same sha256 rule as for built modules."""
    try:
        cached = json.loads(path.read_text())
        files, entry = cached["files"], cached["functions"][name]
        valid = (isinstance(files, dict) and f"{module}.h" in files
                 and all(isinstance(k, str) and isinstance(v, str) for k, v in files.items())
                 and all(isinstance(entry[port], list) and all(isinstance(p, str)
                                                               for p in entry[port])
                         for port in ("inputs", "params", "outputs"))
                 and cached["sha256"] == _text_digest(cached))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return cached if valid else None
