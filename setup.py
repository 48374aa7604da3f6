"""Build hook: copy the shipped demos and RL Zoo hyperparameters into the package (``sb3_iq/_shipped/``).

They live at the top of the repository (``expert_data/``, ``hyperparams/``); a wheel or a non-editable install needs
its own copies, which ``sb3_iq.paths`` finds there. Everything else is configured in ``setup.cfg``.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SHIPPED = {"expert_data": ["*.npz", "manifest.json", "README.md"], "hyperparams": ["*.yml", "experts/*.yml"]}


class BuildPyWithShippedData(build_py):
    """``build_py`` that also copies ``SHIPPED`` into ``<build_lib>/sb3_iq/_shipped/``."""

    def run(self) -> None:
        super().run()
        target = Path(self.build_lib) / "sb3_iq" / "_shipped"
        for folder, patterns in SHIPPED.items():
            for pattern in patterns:
                for source in sorted((ROOT / folder).glob(pattern)):
                    destination = target / folder / source.relative_to(ROOT / folder)
                    destination.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(source, destination)


setup(cmdclass={"build_py": BuildPyWithShippedData})
