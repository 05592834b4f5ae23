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

SCENARIO_FOLDERS = ("paper", "controllers")  # config/ subfolders searched for a bare name


def find_file(name, what: str, folders=(), base: Path | None = None) -> Path:
    """The file a user means by ``name``: a path (as given, or relative to ``base``), else
    under config/, else (a bare name) in one of config/<folders>; ``.yaml`` may be left out.
    ConfigError naming ``what`` and where it looked (with close names) when there is none,
    or when a bare name is in several folders."""
    from wmr_controller.common.errors import ConfigError  # noqa: PLC0415

    text = str(name)
    variants = [text] if text.endswith((".yaml", ".yml")) else [text, text + ".yaml"]
    roots = [Path.cwd()] + ([base] if base is not None else []) + [CONFIG_DIR]
    for root in roots:
        for v in variants:
            if (root / v).is_file():
                return root / v
    found = [
        CONFIG_DIR / f / v for f in folders for v in variants if (CONFIG_DIR / f / v).is_file()
    ]
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        names = ", ".join(str(p.relative_to(CONFIG_DIR)) for p in found)
        raise ConfigError(f"{what}: {text} is ambiguous: {names} (name the folder)")
    places = ", ".join(["", *folders])  # "" is config/ itself
    hint = _close_names(text, folders)
    raise ConfigError(
        f"{what}: file not found: {text} (looked in {Path.cwd()} and in {CONFIG_DIR}: "
        f"{places.lstrip(', ') or '.'}{' and itself' if folders else ''}){hint}"
    )


def _close_names(text: str, folders) -> str:
    """'; did you mean paper/x?' for known config files whose name is close to ``text``."""
    import difflib  # noqa: PLC0415

    known = {}  # name as typed (folder/stem and bare stem) -> folder/stem
    for f in ("", *folders):
        for p in sorted((CONFIG_DIR / f).glob("*.yaml")):
            rel = str(p.relative_to(CONFIG_DIR).with_suffix(""))
            known.setdefault(rel, rel)
            known.setdefault(p.stem, rel)
    typed = text.removesuffix(".yaml")
    close = difflib.get_close_matches(typed, list(known), n=3, cutoff=0.75)
    close = list(dict.fromkeys(known[c] for c in close))
    return f"; did you mean {' or '.join(close)}?" if close else ""
