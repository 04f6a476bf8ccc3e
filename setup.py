"""Package layout only (metadata lives in pyproject.toml).

export/ and sim_check/ sit at the top of the repository, next to funart/, because they are
separate concerns with their own heavy dependencies (CoACD, MuJoCo, usd-core); they install as
``funart.export`` and ``funart.sim_check``. The shipped model weights in assets/ install as
``funart.assets`` data.
"""

from setuptools import find_packages, setup


def _mapped(folder: str, namespace: str) -> list[str]:
    found = find_packages(include=[folder, f"{folder}.*"])
    return [namespace + name[len(folder):] for name in found]


setup(
    packages=find_packages(include=["funart", "funart.*"])
    + _mapped("export", "funart.export")
    + _mapped("sim_check", "funart.sim_check")
    + ["funart.assets"],
    package_dir={
        "funart": "funart",
        "funart.export": "export",
        "funart.sim_check": "sim_check",
        "funart.assets": "assets",
    },
    package_data={"funart.assets": ["*", "**/*"], "funart.viewer": ["static/*", "static/vendor/*"], "funart.train": ["recipes/*.toml"]},
)
