"""Package discovery for the one `boompump` namespace (metadata in pyproject.toml).

The top-level pump/, controllers/ and models/ folders are the subpackages boompump.pump, boompump.controllers and
boompump.models; every package under each root is found here, so a new subpackage ships without a hand list.
"""

from setuptools import find_packages, setup

ROOTS = {"boompump": "boompump", "boompump.pump": "pump", "boompump.controllers": "controllers",
         "boompump.models": "models"}
packages = []
for name, folder in ROOTS.items():
    packages += [name] + [f"{name}.{sub}" for sub in find_packages(folder)]
setup(packages=packages, package_dir=ROOTS)
