"""PettingZoo is an optional extra: nothing in igrl but world_service.pettingzoo imports it."""

import subprocess
import sys

IMPORT_EVERYTHING_ELSE = """
import importlib, pkgutil, sys
for package in ("protocol", "world_service", "agent_worker", "orchestrator"):
    for info in pkgutil.walk_packages(importlib.import_module(package).__path__, package + "."):
        if info.name != "world_service.pettingzoo" and not info.name.endswith(".__main__"):
            importlib.import_module(info.name)
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("pettingzoo", "gymnasium"))
assert not loaded, loaded
"""


def test_no_igrl_module_but_the_adapter_imports_pettingzoo():
    subprocess.run([sys.executable, "-c", IMPORT_EVERYTHING_ELSE], check=True, timeout=120)
