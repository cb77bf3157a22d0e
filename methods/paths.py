"""The repository's root folder: the one definition every package and tool
uses (scene files, matrices, the truth cache, code hashes, git provenance)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
