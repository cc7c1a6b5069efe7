"""Map the fixed top-level folders onto the ``grainheat`` namespace (see pyproject.toml)."""
from setuptools import find_packages, setup

TOP_LEVEL = ("services", "clients", "db")
package_dir = {}
for top in TOP_LEVEL:
    for sub in [""] + find_packages(top):
        dotted = f"{top}.{sub}" if sub else top
        package_dir[f"grainheat.{dotted}"] = dotted.replace(".", "/")

# shipped data: the database and its HDF5 arrays (a folder below data/), the model and its
# card, the validation packing; the scene files (tests/test_wheel.py checks the wheel has all)
DATA = {"grainheat.db": ["data/*.sqlite", "data/*.onnx", "data/*.json", "data/*.h5",
                         "data/grainheat.arrays/*.h5", "data/packings/*.h5"],
        "grainheat.clients": ["scenes/*.toml"]}

setup(packages=sorted(package_dir), package_dir=package_dir, package_data=DATA,
      exclude_package_data={"grainheat.db": ["data/*.sqlite-wal", "data/*.sqlite-shm"]})
