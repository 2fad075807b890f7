"""Our NAO H25 V5 description, authored from the published figures.

``NAO_URDF`` is the generated URDF (regenerate with ``python -m robots.nao.generate``).
"""

from pathlib import Path

NAO_URDF: Path = Path(__file__).resolve().parent / "nao.urdf"

__all__ = ["NAO_URDF"]
