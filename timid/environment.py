"""What the code runs on: versions, device and threads, for notebooks and bug reports."""

from __future__ import annotations

import platform
from importlib import metadata

PACKAGES = ("timid", "torch", "lightning", "torchmetrics", "transformers", "pybullet",
            "opencv-python-headless", "numpy", "papermill", "jupyter-book")


def environment_report() -> dict[str, str]:
    """Python, platform, compute device, thread count and the versions of key packages."""
    import torch

    report = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "device": torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu",
        "torch threads": str(torch.get_num_threads()),
    }
    for package in PACKAGES:
        try:
            report[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            report[package] = "not installed"
    return report
