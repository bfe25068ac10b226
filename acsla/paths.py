"""Where the project's files live: models/, assets/ and train/ sit beside the package in a checkout
(an editable install), and inside it (acsla/models, ...) in an installed wheel (pyproject maps them)."""
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
ROOT = PACKAGE.parent


def _shipped(name: str) -> Path:
    """The folder inside the installed package, else the checkout's one beside it."""
    inside = PACKAGE / name
    return inside if inside.is_dir() else ROOT / name


MODELS = _shipped("models")
ASSETS = _shipped("assets")
TRAIN = _shipped("train")
SCENARIOS = PACKAGE / "scenarios"
AUV_XML = MODELS / "auv" / "auv.xml"
ARENA_XML = MODELS / "arena" / "arena.xml"


def require_checkout() -> None:
    """The hull and arena models and the heightmaps ship with the package (or lie in the checkout)."""
    if not AUV_XML.exists() or not ASSETS.exists():
        raise FileNotFoundError(f"acsla's models and heightmaps are missing ({MODELS}, {ASSETS}): reinstall the package (pip install .), or install a checkout with pip install -e .")
