"""Paths of what the nsa-cosim wheel installs: the two FMI 2.0 Co-Simulation FMUs, their
prebuilt libraries and the experiment files, all under ``<prefix>/share/nsa-cosim/``, beside
the ``nsa-cosim`` command (``<prefix>/bin/nsa-cosim``), which finds them there itself.

    >>> import nsa_cosim
    >>> nsa_cosim.fmu_paths()["controller"].name
    'NsaController.fmu'
"""

import sysconfig
from pathlib import Path

__all__ = ["share_dir", "fmu_paths", "models_dir", "executable"]


def share_dir() -> Path:
    """``<prefix>/share/nsa-cosim`` of the environment this package is installed in."""
    d = Path(sysconfig.get_path("data")) / "share" / "nsa-cosim"
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: not found (is the nsa-cosim wheel installed in this environment?)")
    return d


def fmu_paths() -> dict:
    """The installed FMUs: ``{"controller": .../NsaController.fmu, "plant": .../NsaRobot.fmu}``."""
    d = share_dir() / "fmu"
    paths = {"controller": d / "NsaController.fmu", "plant": d / "NsaRobot.fmu"}
    for p in paths.values():
        if not p.is_file():
            raise FileNotFoundError(f"{p}: missing from the installed nsa-cosim wheel")
    return paths


def models_dir() -> Path:
    """The installed experiment and system files (a copy of the project's ``models/``)."""
    return share_dir() / "models"


def executable() -> Path:
    """The installed ``nsa-cosim`` command."""
    return Path(sysconfig.get_path("scripts")) / "nsa-cosim"
