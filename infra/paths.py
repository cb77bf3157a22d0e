"""The repository's root folder: the one definition every package and tool
uses (scene files, matrices, the truth cache, code hashes, git provenance)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
# the truth cache's folder: $PENUMBRA_CACHE, else cache/reference in the repository (here, not in
# reference/cache.py, so that the report can find the cache's manifest without loading Mitsuba)
DEFAULT_TRUTH_CACHE = REPO_ROOT / "cache" / "reference"


def truth_cache_dir() -> Path:
    import os

    return Path(os.environ.get("PENUMBRA_CACHE") or DEFAULT_TRUTH_CACHE)  # empty means unset, not the current folder

# A name made into one path component is at most this many characters: file
# systems refuse components over 255 bytes, and the report appends sizes,
# methods and suffixes to a scene's part (``convergence_<scene>_<size>_<method>.png``).
MAX_NAME_PART = 80
_NAME_HASH = 12  # hex digits of the sha256 of the whole name that end a shortened part


def safe_name(name: str, fallback: str = "scene") -> str:
    """A scene (or matrix) name made safe as one path component: characters
    other than ``[A-Za-z0-9._-]`` become ``_``, leading dots are stripped (no
    ``..``, no hidden files); an empty result falls back to ``fallback`` (e.g.
    the file's stem), itself made safe, and then to ``"scene"``. A result
    longer than ``MAX_NAME_PART`` keeps its first characters and ends in
    ``-`` and a hash of the whole name, so that "File name too long" cannot
    happen and two long names that share a beginning stay apart."""
    import hashlib
    import re

    for candidate in (name, fallback):
        cleaned = re.sub(r"[^A-Za-z0-9._-]", "_", str(candidate)).lstrip(".")
        if len(cleaned) > MAX_NAME_PART:
            digest = hashlib.sha256(str(candidate).encode("utf-8", "surrogatepass")).hexdigest()[:_NAME_HASH]
            cleaned = f"{cleaned[:MAX_NAME_PART - _NAME_HASH - 1]}-{digest}"
        if cleaned:
            return cleaned
    return "scene"
