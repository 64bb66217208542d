"""Builds the FMI runtime's C pieces at install (``cosim/fmi/README.md``); the rest of the
metadata is in pyproject.toml. A build that fails leaves the install working: ``cosim`` then
compiles the pieces on first use (``cosim.fmi.runtime``)."""
import filecmp
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from cosim.fmi import runtime  # noqa: E402  (stdlib-only at import)

PIECES = {"fmi2_pyslave": "fmi2_pyslave.c", "cosim_fmi2_call": "fmi2_call.c",
          "cosim_law_call": "law_call.c", "cosim_plant_step": "plant_step.c",
          "cosim_controller_step": "controller_step.c"}
# the FMU runtime loads the shared libpython itself (non-Python hosts), as its first-use build does
LINK = {"fmi2_pyslave": runtime.libpython_flags(), "cosim_fmi2_call": [], "cosim_law_call": [],
        "cosim_plant_step": [], "cosim_controller_step": []}


class StampedBuild(build_ext):
    """build_ext that writes, beside each built piece (in the build folder and, for an editable
    install, in the source tree), the digest of what it was built from. A piece in the source tree
    that this build did not write (a non-editable install from a tree an editable one built) keeps
    its own stamp: the digest is the build's, not that file's. So does a piece whose build failed
    (the pieces are optional): the file an earlier build left is not this build's."""

    def run(self):
        self._built = set()
        super().run()
        build_py = self.get_finalized_command("build_py")
        for ext in self.extensions:
            if ext.name not in self._built:
                continue
            built = Path(self.get_ext_fullpath(ext.name))
            package, _, _ = self.get_ext_fullname(ext.name).rpartition(".")
            stamp = runtime.source_digest(PIECES[ext.name.rsplit(".", 1)[-1]]) + "\n"
            for so in {built, Path(build_py.get_package_dir(package)) / built.name}:
                if so.is_file() and (so == built or filecmp.cmp(so, built, shallow=False)):
                    so.with_name(so.name + ".sha1").write_text(stamp)

    def build_extension(self, ext):
        # an optional piece that fails raises here, and build_ext reports it and goes on
        super().build_extension(ext)
        self._built.add(ext.name)


setup(
    ext_modules=[Extension(f"cosim.fmi.{stem}", sources=[f"cosim/fmi/native/{src}"],
                           include_dirs=["cosim/fmi/native/third_party"], optional=True,
                           # a header's change rebuilds the pieces (build_ext compares times)
                           depends=sorted(str(h) for h in Path("cosim/fmi/native").glob("*.h")),
                           extra_compile_args=[f for f in LINK[stem] if f.startswith("-D")],
                           extra_link_args=[f for f in LINK[stem] if not f.startswith("-D")])
                 for stem, src in PIECES.items()] if sys.platform.startswith("linux") else [],
    cmdclass={"build_ext": StampedBuild},
)
