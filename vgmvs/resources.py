"""The files that ship with vgmvs: bundled scenes, run/bench/collect/adapt/pretrain configs, the pre-trained
model and its per-scene artifacts.

In a checkout they are the repository's ``scenes/``, ``configs/``, ``models/`` and ``artifacts/`` folders; a wheel
carries the same folders as the data package ``vgmvs_data`` (``setup.py`` maps them). Both are found here through
the import system (:func:`folder`), so an editable install, a wheel and a plain install behave the same, whatever the
current directory. Installs must be unpacked on disk (the simulator and the checkpoint loaders need file paths).

Relative input paths in a config (``estimator.checkpoint: models/...``, ``adapter.path: artifacts/...``,
``scene.path``) are looked up by :func:`resolve_config_paths`, first match wins:

1. the config file's own folder,
2. the current directory (a checkout's ``vgmvs run configs/x.yaml`` from the repository root),
3. the bundled data (so ``models/...`` and ``artifacts/...`` in a shipped or copied-out config work anywhere).

A path found in none of them is left as written, and the component that opens it reports it missing.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.util
import json
import shutil
from pathlib import Path
from typing import Any

from vgmvs.config import ConfigError

DATA_PACKAGE = "vgmvs_data"
FOLDERS = ("scenes", "configs", "models", "artifacts")
CONFIG_SUFFIX = ".yaml"
# strings that may name a file: they contain a folder separator or end like a file we read
_FILE_SUFFIXES = (".yaml", ".yml", ".json", ".safetensors", ".pt", ".pth", ".bin", ".png", ".jpg", ".obj", ".urdf")


class BundledDataError(ConfigError):
    """A bundled file or config name that does not exist (bad input: exit 2 on the command line)."""


def folder(name: str) -> Path:
    """The bundled folder ``name`` (one of FOLDERS) on disk.

    The folders are data-only (namespace) packages; their location comes from the import system
    (``importlib.util.find_spec(...).submodule_search_locations``) rather than ``importlib.resources.files``,
    whose namespace reader rejects the placeholder entry setuptools' editable finder adds to ``__path__``
    (Python 3.11: ``NotADirectoryError: MultiplexedPath only supports directories``).
    """
    if name not in FOLDERS:
        raise ValueError(f"{name!r} is not a bundled folder; bundled: {', '.join(FOLDERS)}")
    try:
        spec = importlib.util.find_spec(f"{DATA_PACKAGE}.{name}")
    except ModuleNotFoundError:
        spec = None
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        if Path(location).is_dir():
            return Path(location).resolve()
    checkout = Path(__file__).resolve().parents[1]  # a source checkout used without installing (PYTHONPATH=.)
    if (checkout / "setup.py").is_file() and (checkout / name).is_dir():
        return checkout / name
    raise BundledDataError(f"the bundled {name}/ folder is not installed (no package {DATA_PACKAGE}.{name}); "
                           "reinstall vgmvs")


def bundled_path(rel: str | Path) -> Path | None:
    """``models/x/model.safetensors`` -> the bundled file or folder, or None when nothing bundled has that path."""
    parts = Path(rel).parts
    if not parts or parts[0] not in FOLDERS or Path(rel).is_absolute():
        return None
    try:
        path = folder(parts[0]).joinpath(*parts[1:])
    except BundledDataError:
        return None
    return path if path.exists() else None


def config_names() -> list[str]:
    """Every bundled config by name: ``ram_insertion_oracle``, ``bench/table1``, ``collect/kinematic``, ..."""
    root = folder("configs")
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob(f"*{CONFIG_SUFFIX}"))


def config_path(name: str) -> Path:
    """The bundled config ``name`` (as config_names() lists it, with or without ``.yaml``, with or without a
    leading ``configs/``)."""
    key = name[:-len(CONFIG_SUFFIX)] if name.endswith(CONFIG_SUFFIX) else name
    key = key.removeprefix("configs/")
    path = folder("configs") / f"{key}{CONFIG_SUFFIX}"
    if ".." in Path(key).parts or not path.is_file():
        names = config_names()
        close = difflib.get_close_matches(key, names, n=3, cutoff=0.75) or [n for n in names if key in n][:3]
        hint = f"; did you mean {', '.join(close)}?" if close else "; `vgmvs configs list` lists them"
        raise BundledDataError(f"{name}: no such file and no bundled config of that name{hint}")
    return path


def find_config(arg: str) -> Path:
    """A config argument: an existing file, else a bundled config name. Raises BundledDataError."""
    path = Path(arg)
    if path.is_file():
        return path
    if path.is_dir():
        raise BundledDataError(f"{arg}: is a folder, not a config file")
    return config_path(arg)


def copy_config(name: str, dest: str | Path, *, force: bool = False) -> Path:
    """Copy bundled config ``name`` (or every config under a group such as ``bench``, or ``all``) into ``dest``;
    returns the folder or file written. Existing files are kept unless ``force``."""
    root = folder("configs")
    dest = Path(dest)
    if name in ("all", "."):
        sources = [root / f"{n}{CONFIG_SUFFIX}" for n in config_names()]
    elif (root / name).is_dir() and ".." not in Path(name).parts:
        sources = [root / f"{n}{CONFIG_SUFFIX}" for n in config_names() if n.startswith(f"{name.rstrip('/')}/")]
    else:
        sources = [config_path(name)]
    targets = []
    for src in sources:
        rel = src.relative_to(root)
        target = dest / rel if len(sources) > 1 else (dest / src.name if dest.is_dir() or not dest.suffix else dest)
        if target.exists() and not force:
            raise FileExistsError(f"{target}: already exists; pass --force to overwrite it")
        targets.append((src, target))
    for src, target in targets:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return targets[0][1] if len(targets) == 1 else dest


def looks_like_path(value: str) -> bool:
    if not value or "\n" in value or "://" in value or "{" in value:
        return False
    return "/" in value or value.lower().endswith(_FILE_SUFFIXES)


def resolve_input_path(value: str, config_dir: Path | None) -> str:
    """The module docstring's rule for one relative path; absolute paths and misses come back unchanged."""
    path = Path(value).expanduser()
    if path.is_absolute():
        return str(path)
    if config_dir is not None and (config_dir / path).exists():
        return str((config_dir / path).resolve())
    if path.exists():
        return value
    bundled = bundled_path(path)
    return str(bundled) if bundled is not None else value


def resolve_config_paths(data: Any, config_dir: Path | None, sections: tuple[str, ...]) -> Any:
    """A copy of a config dict whose relative input paths under ``sections`` are resolved (module docstring).

    Only strings that look like a path (they contain ``/`` or end in a data-file suffix) and that exist in one
    of the three places are rewritten; templates such as ``artifacts/{task}/sim3.json`` are left for the code
    that fills them in (it calls resolve_input_path on the result).
    """
    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: walk(v) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        if isinstance(node, str) and looks_like_path(node):
            return resolve_input_path(node, config_dir)
        return node

    if not isinstance(data, dict):
        return data
    return {k: (walk(v) if k in sections else v) for k, v in data.items()}


def _walk_strings(node: Any, prefix: str):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _walk_strings(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _walk_strings(v, f"{prefix}[{i}]")
    elif isinstance(node, str):
        yield prefix, node


def safetensors_problem(path: str | Path) -> str | None:
    """Why ``path`` is not a complete safetensors file (reads the header only), or None when it is one."""
    p = Path(path)
    size = p.stat().st_size
    with p.open("rb") as f:
        head = f.read(8)
        if len(head) < 8:
            return f"not a safetensors file ({size} bytes, shorter than its 8-byte header length)"
        n = int.from_bytes(head, "little")
        if n > size - 8:
            return f"not a safetensors file (its first 8 bytes give a header of {n} bytes; the file has {size})"
        try:
            header = json.loads(f.read(n))
        except (UnicodeDecodeError, ValueError):
            return "not a safetensors file (its header is not JSON)"
    if not isinstance(header, dict):
        return "not a safetensors file (its header is not a JSON object)"
    ends = [t["data_offsets"][1] for k, t in header.items()
            if k != "__metadata__" and isinstance(t, dict) and len(t.get("data_offsets", ())) == 2]
    need = 8 + n + max(ends, default=0)
    if need > size:
        return f"truncated safetensors file ({size} bytes, its header describes {need}: an interrupted copy?)"
    return None


def check_input_files(data: dict[str, Any], source: str, sections: tuple[str, ...]) -> None:
    """Refuse a config whose sections name an existing ``.safetensors`` file that is not a complete one, naming
    the field (before any component loads it: the loaders' own errors are tracebacks)."""
    problems = []
    for key in sections:
        for field, value in _walk_strings(data.get(key), key):
            if value.endswith(".safetensors") and Path(value).is_file():
                why = safetensors_problem(value)
                if why:
                    problems.append(f"{source}: {field}: {value}: {why}; point it at a complete .safetensors file")
    if problems:
        raise ConfigError("\n".join(problems))


_DIGESTS: dict[tuple[str, int, int], str] = {}  # (resolved path, size, mtime) -> digest: each file hashed once


def input_digests(run: dict[str, Any]) -> dict[str, str]:
    """The files a config reads (model checkpoints, adaptation artifacts, ...): for each path string in ``run``
    that names an existing file, the first 16 hex digits of its SHA-256. A fingerprint that holds the path only
    cannot tell a finished run from one whose checkpoint was overwritten in place since (bench trials,
    fine-tunes). A file is hashed again only when its size or modification time changed."""
    out: dict[str, str] = {}

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
        elif isinstance(node, str) and looks_like_path(node):
            path = Path(resolve_input_path(node, None))
            if path.is_file():
                st = path.stat()
                key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
                if key not in _DIGESTS:
                    digest = hashlib.sha256()
                    with open(path, "rb") as f:
                        for block in iter(lambda: f.read(1 << 20), b""):
                            digest.update(block)
                    _DIGESTS[key] = digest.hexdigest()[:16]
                out[node] = _DIGESTS[key]

    walk(run)
    return out
