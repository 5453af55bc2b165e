"""The compiled parts of igrl, each written once: the rules kernel of the world service
(world_service/_kernel.c) and the learners' hot path (agent_worker/_tabular.c), sharing the
counter-based draws of protocol/draws.h and the buffer checks of protocol/buffers.h.

Everything else is in pyproject.toml.  The flags keep results bit-identical across machines:
no -march=native, and no fused multiply-add contraction (-ffp-contract=off).
"""

from setuptools import Extension, setup

FLAGS = ["-O2", "-ffp-contract=off", "-std=c11", "-Wall", "-Wextra", "-Wno-unused-parameter",
         "-Wno-missing-field-initializers"]


def kernel(name: str, source: str) -> Extension:
    return Extension(name, sources=[source], include_dirs=["protocol"],
                     depends=["protocol/draws.h", "protocol/buffers.h"], extra_compile_args=FLAGS)


setup(ext_modules=[kernel("world_service._kernel", "world_service/_kernel.c"),
                   kernel("agent_worker._tabular", "agent_worker/_tabular.c")])
