"""The compiled parts of igrl, each written once: the rules kernel of the world service
(world_service/_kernel.c) and the learners' hot path (agent_worker/_tabular.c), sharing the
counter-based draws of protocol/draws.h and the buffer checks of protocol/buffers.h.

Everything else is in pyproject.toml.  The flags keep results bit-identical across machines:
no -march=native, and no fused multiply-add contraction.  Both kernels are optional: where
they cannot be built (no C compiler), the install goes on without them and igrl runs their
numpy twins (protocol/backend.py).
"""

import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, ExecError, PlatformError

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
# A compiler that fails or is missing, a failed link (CompileError and LinkError are CCompilerErrors), no
# MSVC found (PlatformError).
BUILD_ERRORS = (CCompilerError, ExecError, PlatformError)


class OptionalBuildExt(build_ext):
    """build_ext with each compiler's flags, where a kernel that cannot be compiled or linked
    is left out (igrl then runs its pure-Python twin) and said so in one line."""

    def build_extensions(self) -> None:
        flags = MSVC_FLAGS if self.compiler.compiler_type == "msvc" else UNIX_FLAGS
        for extension in self.extensions:
            extension.extra_compile_args = flags
        self.skipped: list[str] = []
        super().build_extensions()
        # What is not built is no output: neither copied into the source tree (editable installs) nor listed.
        self.extensions = [e for e in self.extensions if e.name not in self.skipped]
        if self.skipped:
            print(f"igrl: the compiled kernels ({', '.join(self.skipped)}) were skipped, as they could not be "
                  "built here (no working C compiler, or see its errors above); igrl will run its pure-Python "
                  "fallback: the same results, 8 to 50 times slower (bench/bench_backends.py)",
                  file=sys.stderr, flush=True)

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except BUILD_ERRORS:
            self.skipped.append(ext.name)


def kernel(name: str, source: str) -> Extension:
    return Extension(name, sources=[source], include_dirs=["protocol"],
                     depends=["protocol/draws.h", "protocol/buffers.h"])


setup(ext_modules=[kernel("world_service._kernel", "world_service/_kernel.c"),
                   kernel("agent_worker._tabular", "agent_worker/_tabular.c")],
      cmdclass={"build_ext": OptionalBuildExt})
