"""Where the package's config/ lives: the source tree's, else the installed share."""

from __future__ import annotations

from pathlib import Path

SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the repository, when run from source
DOCS_DIR = SOURCE_ROOT / "docs"  # generated documents are written here (source tree only)


def _config_dir() -> Path:
    """config/ of the source tree, else the installed share/wmr_controller/config."""
    source = SOURCE_ROOT / "config"
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415

        return Path(get_package_share_directory("wmr_controller")) / "config"
    except (ImportError, LookupError, ValueError):
        return source


CONFIG_DIR = _config_dir()
