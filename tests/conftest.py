from __future__ import annotations

import os
from pathlib import Path

# Headless rendering: MuJoCo picks its GL back end when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

ROOT = Path(__file__).resolve().parents[1]


def paper_instances() -> Path:
    """The paper's instances: ``$KINOTAMP_PAPER_INSTANCES`` or ``../shared/paper-instances``."""
    env = os.environ.get("KINOTAMP_PAPER_INSTANCES")
    return Path(env) if env else ROOT.parent / "shared" / "paper-instances"


@pytest.fixture(autouse=True)
def no_model_credentials(monkeypatch):
    """No test reaches a real model endpoint, whatever the machine's environment holds."""
    for var in (
        "OPENAI_API_KEY",
        "OPENAI_BASE_URL",
        "KINOTAMP_VLM_API_KEY",
        "KINOTAMP_VLM_BASE_URL",
        "KINOTAMP_VLM_MODEL",
    ):
        monkeypatch.delenv(var, raising=False)


@pytest.fixture(scope="session")
def paper_dir() -> Path:
    d = paper_instances()
    if not d.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"paper instances not found at {d}")
        pytest.skip(f"paper instances not found at {d}")
    return d
