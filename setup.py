"""diomix: cooperative MARL with Dynamic Intra-Option Mixtures, in the PyMARL tradition.

The code runs from src/ (``python src/main.py ...``); installing the project installs its
dependencies only, so that the generic top-level names of src/ (envs, modules, utils) never
land in site-packages.
"""
from setuptools import setup

setup(
    name="diomix",
    version="0.1.0",
    description="DIOMIX, VDN, QMIX and LDSA for cooperative multi-agent RL on SMAX (numpy) and PettingZoo MPE",
    python_requires=">=3.10",
    packages=[],
    install_requires=[
        "torch>=2.1",
        "numpy>=1.26",
        "numba>=0.60",
        "pettingzoo>=1.24",
        "mpe2>=1.0",
        "gymnasium>=1.0",
        "sacred>=0.8.5",
        "pyyaml>=6.0",
        "tensorboard>=2.14",
        "matplotlib>=3.8",
        "imageio>=2.31",
    ],
    extras_require={"test": ["pytest>=8"], "sweep": ["ray>=2.9"]},
)
