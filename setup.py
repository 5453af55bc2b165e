"""The compiled part of igrl: the rules kernel of the world service (world_service/_kernel.c).

Everything else is in pyproject.toml.  The flags keep results bit-identical across machines:
no -march=native, and no fused multiply-add contraction (-ffp-contract=off).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "world_service._kernel",
            sources=["world_service/_kernel.c"],
            include_dirs=["protocol"],
            depends=["protocol/draws.h"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-std=c11", "-Wall", "-Wextra", "-Wno-unused-parameter",
                                "-Wno-missing-field-initializers"],
        )
    ],
)
