"""Map the fixed top-level folders onto the ``grainheat`` namespace (see pyproject.toml)."""
from setuptools import find_packages, setup

TOP_LEVEL = ("services", "clients", "db")
package_dir = {}
for top in TOP_LEVEL:
    for sub in [""] + find_packages(top):
        dotted = f"{top}.{sub}" if sub else top
        package_dir[f"grainheat.{dotted}"] = dotted.replace(".", "/")

setup(packages=sorted(package_dir), package_dir=package_dir,
      package_data={"grainheat.db": ["*.sql", "data/*"], "grainheat.clients": ["scenes/*.toml"]})
