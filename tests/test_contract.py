"""The contract package stands alone: importing all of it loads neither side of the project
and nothing that simulates or learns, so the service can install without them."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import dilemma_contract

HEAVY = ("torch", "gymnasium", "highway_env", "pygame", "trainer", "backend", "fastapi")


def loaded_after_importing(modules: list[str]) -> list[str]:
    code = (f"import importlib, sys\nfor m in {modules!r}: importlib.import_module(m)\n"
            f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    return result.stdout.split()


def test_importing_the_whole_contract_loads_no_simulator_learner_or_service():
    modules = [f"dilemma_contract.{m.name}"
               for m in pkgutil.iter_modules(dilemma_contract.__path__)]
    assert len(modules) >= 8
    assert loaded_after_importing(modules) == []


def test_the_service_app_loads_no_simulator_or_learner():
    assert set(loaded_after_importing(["backend.app"])) & {"torch", "gymnasium", "highway_env",
                                                           "pygame", "trainer"} == set()
