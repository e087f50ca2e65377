"""Which packages the distribution has and where their files are; everything else is in pyproject.toml.

The code: ``vgmvs*`` under the repository root and under ``plugins/``. The bundled data: the folders ``scenes/``,
``configs/``, ``models/`` and ``artifacts/`` stay at the repository root (the README's paths such as
``configs/ram_insertion.yaml`` work in a checkout) and are mapped into the data-only package ``vgmvs_data``, one
subpackage per folder, so a wheel carries them as ``vgmvs_data/configs/...``. ``vgmvs.resources`` finds them
through importlib.resources, in a wheel and in an editable install alike.
"""

from pathlib import Path

from setuptools import find_namespace_packages, setup

ROOT = Path(__file__).resolve().parent
DATA_FOLDERS = ("scenes", "configs", "models", "artifacts")
DATA_FILES = ["*.yaml", "*.json", "*.md", "*.csv", "*.safetensors", "*.png", "*.jpg", "*.obj", "*.mtl", "*.urdf"]


def data_packages() -> list[str]:
    """``vgmvs_data.<folder>[.<sub>...]`` for every folder under the bundled data folders."""
    packages = []
    for top in DATA_FOLDERS:
        for d in sorted([ROOT / top, *(p for p in (ROOT / top).rglob("*") if p.is_dir())]):
            rel = d.relative_to(ROOT)
            if any(part.startswith((".", "__")) for part in rel.parts):
                continue
            bad = [part for part in rel.parts if not part.isidentifier()]
            if bad:  # a package name must be an identifier, or its files would silently stay out of the wheel
                raise SystemExit(f"error: {rel}: bundled folder names must be Python identifiers (got {bad[0]!r}); "
                                 "rename it, e.g. with underscores")
            packages.append("vgmvs_data." + ".".join(rel.parts))
    return packages


code = find_namespace_packages(".", include=["vgmvs", "vgmvs.*"]) \
    + find_namespace_packages("plugins", include=["vgmvs*"])
data = data_packages()
setup(
    packages=code + data,
    package_dir={**{p: f"plugins/{p}" for p in code if "." not in p and (ROOT / "plugins" / p).is_dir()},
                 **{f"vgmvs_data.{top}": top for top in DATA_FOLDERS}},
    package_data={"": ["*.yaml", "*.json", "*.md", "*.png", "*.safetensors", "*.urdf", "*.obj"],
                  **{p: DATA_FILES for p in data}},
)
