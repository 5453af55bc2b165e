"""The compiled parts of igrl: the learners' hot path (agent_worker/_tabular.c).

Everything else is in pyproject.toml.  The flags keep results bit-identical across machines:
no -march=native, and no fused multiply-add contraction (-ffp-contract=off).
"""

from setuptools import Extension, setup

FLAGS = ["-O2", "-ffp-contract=off", "-std=c11", "-Wall", "-Wextra", "-Wno-unused-parameter",
         "-Wno-missing-field-initializers"]

setup(
    ext_modules=[
        Extension("agent_worker._tabular", sources=["agent_worker/_tabular.c"], include_dirs=["protocol"],
                  depends=["protocol/draws.h"], extra_compile_args=FLAGS),
    ],
)
