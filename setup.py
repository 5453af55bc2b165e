"""The compiled parts of igrl, each written once: the rules kernel of the world service
(world_service/_kernel.c) and the learners' hot path (agent_worker/_tabular.c), sharing the
counter-based draws of protocol/draws.h and the buffer checks of protocol/buffers.h.

Everything else is in pyproject.toml.  The flags keep results bit-identical across machines:
no -march=native, and no fused multiply-add contraction.
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

# GCC and Clang: -ffp-contract=off forbids fused multiply-adds (GCC in its GNU modes and Clang make them by default).
UNIX_FLAGS = ["-O2", "-ffp-contract=off", "-std=c11", "-Wall", "-Wextra", "-Wno-unused-parameter",
              "-Wno-missing-field-initializers"]
# MSVC (setuptools adds /O2): /fp:precise keeps the source's order and rounding; it contracts
# only with /fp:contract since Visual Studio 2022 17.0 ("In Visual Studio 2022 version 17.0
# and later, fp_contract defaults to off", learn.microsoft.com/cpp/preprocessor/fp-contract;
# "/fp:contract ... allows the compiler to generate floating-point contractions when you
# specify /fp:precise", learn.microsoft.com/cpp/build/reference/fp-specify-floating-point-behavior).
# Older versions contracted under /fp:precise: protocol/buffers.h says #pragma fp_contract(off).
MSVC_FLAGS = ["/std:c11", "/fp:precise"]


class FlagsPerCompiler(build_ext):
    """build_ext with each compiler's flags."""

    def build_extensions(self) -> None:
        flags = MSVC_FLAGS if self.compiler.compiler_type == "msvc" else UNIX_FLAGS
        for extension in self.extensions:
            extension.extra_compile_args = flags
        super().build_extensions()


def kernel(name: str, source: str) -> Extension:
    return Extension(name, sources=[source], include_dirs=["protocol"],
                     depends=["protocol/draws.h", "protocol/buffers.h"])


setup(ext_modules=[kernel("world_service._kernel", "world_service/_kernel.c"),
                   kernel("agent_worker._tabular", "agent_worker/_tabular.c")],
      cmdclass={"build_ext": FlagsPerCompiler})
